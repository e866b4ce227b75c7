//! Vgate(gamma): the cubic phase gate as SF 0.23's Fock backend applies it.
//!
//! SF builds `x = a + a^+` (hbar = 2) as a *truncated* `cutoff x cutoff` matrix, cubes it, and
//! applies `expm(i gamma/6 x^3)` — cutoff-dependent, not the exact matrix elements of
//! `exp(i gamma x^3 / (3 hbar))`. We diagonalise the real symmetric `X3 = x^3 = V L V^T` once
//! per cutoff ([`VgateBasis`]) and form `U = V e^{i gamma L/6} V^T`,
//! `dU/dgamma = V (i L/6) e^{i gamma L/6} V^T`.

use super::def::{Ctx, Form, GateDef};
pub use super::vgate_basis::VgateBasis;
use num_complex::Complex64 as C;

/// Row-major matrix of Vgate(gamma) at the basis' cutoff.
pub fn matrix(gamma: f64, basis: &VgateBasis, out: &mut [C]) {
    basis.spectral(|l| C::from_polar(1.0, gamma * l / 6.0), out);
}

/// dU/dgamma into `d_gamma`.
pub fn d_matrix(gamma: f64, basis: &VgateBasis, d_gamma: &mut [C]) {
    basis.spectral(
        |l| C::new(0.0, l / 6.0) * C::from_polar(1.0, gamma * l / 6.0),
        d_gamma,
    );
}

/// Nothing to build without the basis (a caller that builds a Vgate makes one,
/// [`GateDef::vgate_basis`]).
fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    if let Some(v) = x.vgate {
        matrix(a[0], v, u);
        if let Some(d) = d {
            d_matrix(a[0], v, d);
        }
    }
}

/// Vgate(gamma): dense, from the basis of the truncated `x^3` in [`Ctx::vgate`].
pub const VGATE: GateDef = GateDef {
    vgate_basis: true,
    ..GateDef::new("Vgate", Form::Dense, build_def)
};
