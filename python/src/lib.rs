//! `cvc._cvc`: the native module under the `cvc` Python package (PyO3 + rust-numpy). It holds
//! the compiled circuit, the trainer entry points and the checkpoint policy; the Python side
//! (`python/cvc/`) wraps them in named, documented, typed calls.

mod arrays;
mod circuit;
mod train;

use pyo3::prelude::*;

pyo3::create_exception!(
    _cvc,
    CircuitError,
    pyo3::exceptions::PyValueError,
    "A circuit that checked cleanly cannot be compiled or evaluated as asked (cutoff, sizes, \
     unbound free parameters, wrong array lengths)."
);

pyo3::create_exception!(
    _cvc,
    TrainError,
    pyo3::exceptions::PyRuntimeError,
    "Training could not start or continue: a bad setting, an unreadable circuit or a refused \
     run directory or checkpoint."
);

#[pymodule]
fn _cvc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CircuitError", m.py().get_type::<CircuitError>())?;
    m.add("TrainError", m.py().get_type::<TrainError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<circuit::Compiled>()?;
    m.add_function(wrap_pyfunction!(circuit::check, m)?)?;
    m.add_class::<train::NativePolicy>()?;
    m.add_function(wrap_pyfunction!(train::train, m)?)?;
    m.add_function(wrap_pyfunction!(train::default_config, m)?)?;
    m.add_function(wrap_pyfunction!(train::run_config, m)?)?;
    m.add_function(wrap_pyfunction!(train::default_label, m)?)?;
    m.add_function(wrap_pyfunction!(train::evaluate, m)?)?;
    Ok(())
}
