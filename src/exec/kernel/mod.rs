//! Linear maps on a state vector viewed as a tensor of "virtual axes" (one per mode for a ket,
//! ket axes then bra axes for a density matrix), their adjoints and the weights that turn a
//! cotangent into parameter derivatives.
//!
//! Layout: row-major, axis 0 slowest, every axis of length `c` (the cutoff); a density matrix
//! `rho[i][j]` is the vector of `2M` axes `(i_0..i_{M-1}, j_0..j_{M-1})`. A gate `U` on mode `k`
//! of a density matrix is `U` on axis `k` followed by `conj(U)` on axis `M + k`
//! (`rho -> U rho U^H`), so pure and mixed states share these kernels.
//!
//! Cotangents follow `dL = Re <g, d psi>` with `<a, b> = sum conj(a_i) b_i`. For
//! `psi_out = A psi_in`: `g_in = A^H g_out` and `dL/dtheta = Re <g_out, dA/dtheta psi_in>
//! = Re sum_{mn} dA[m][n] W[m][n]` with `W[m][n] = sum conj(g_out[..m..]) psi_in[..n..]`
//! (one weight pass serves every real parameter of the gate).
//!
//! The kernel families, one file each: [`dense`] (complex and real-core GEMMs, banded maps),
//! [`diag`] (phase products), [`sector`] (two-axis block maps), [`loss`] (the loss channel's
//! triangular map), [`joint`] (a dense map on several axes) and [`groups`] (the row-pair
//! dot products of the closed-form derivatives), over the layouts of [`layout`]; the lane
//! arithmetic and the run-time AVX2 dispatch they share with the simulator's GEMMs are in
//! [`crate::sim::simd`].

pub mod dense;
pub mod diag;
pub mod groups;
pub mod joint;
pub mod layout;
pub mod loss;
pub mod sector;
#[cfg(test)]
mod tests;

pub use dense::{
    dense_adjoint, dense_apply, dense_apply_banded, dense_apply_prepared, dense_prepare,
    dense_prepared_len, dense_real_apply, dense_real_apply_prepared, dense_real_prepare,
    dense_scratch_len, dense_weights, dense_weights_banded, real_layout,
};
pub use diag::{diag_apply, diag_scale, diag_weights};
pub use groups::{group_weights, Group, SectorAxes};
pub use joint::{joint_apply, joint_scratch_len, joint_weights};
pub use layout::{Geometry, SectorOffsets, SectorTable};
pub use loss::{loss_apply, loss_prepare, loss_prepared_len};
pub use sector::{
    sector_adjoint, sector_apply, sector_apply_real, sector_apply_transposed, sector_real_prepare,
    sector_real_prepared_len, sector_scratch_len, sector_transpose, sector_weights,
};

use crate::sim::simd::{contract_impl, dispatch};
use num_complex::Complex64 as C;

dispatch!(simd
    /// `Re sum dA ∘ W` (with `conj`: `Re sum conj(dA) ∘ W`): a parameter derivative from weights.
    contract => contract_impl(da: &[C], w: &[C], conj: bool) -> f64);
