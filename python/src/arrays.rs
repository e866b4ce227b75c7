//! numpy at the boundary: borrowed float64 arrays read as slices without a copy when they are
//! C-contiguous, results handed to numpy as `ndarray` arrays whose buffers numpy then owns.

use ndarray::{Array, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use std::borrow::Cow;

/// The array's elements in row-major order: borrowed when C-contiguous, else copied.
pub fn flat<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>) -> Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

/// Hands `data` (row-major, `shape`) to numpy without copying it.
pub fn owned<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let a: ArrayD<T> = Array::from_shape_vec(IxDyn(shape), data).map_err(|e| {
        crate::CircuitError::new_err(format!("internal shape mismatch {shape:?}: {e}"))
    })?;
    Ok(a.into_pyarray(py))
}
