//! BSgate(theta, phi): the beamsplitter, in n0+n1 sectors.
//!
//! SF 0.23 convention: `B = exp(theta (e^{i phi} a0 a1^+ - e^{-i phi} a0^+ a1))`, so
//! `B|alpha, 0> = |alpha cos(theta), alpha e^{i phi} sin(theta)>`. Mode matrix
//! `W = [[cos t, -e^{-i phi} sin t], [e^{i phi} sin t, cos t]]` (see [`super::passive`]).

use super::passive::{self, W2};
use super::{SectorTable, I, ZERO};
use num_complex::Complex64 as C;

/// The mode matrix W(theta, phi).
pub fn mode_matrix(theta: f64, phi: f64) -> W2 {
    let ct = C::new(theta.cos(), 0.0);
    let st = C::from_polar(theta.sin(), phi);
    [[ct, -st.conj()], [st, ct]]
}

/// Sector data of BSgate(theta, phi) (table of kind `Sum`).
pub fn matrix(theta: f64, phi: f64, table: &SectorTable, out: &mut [C]) {
    passive::matrix(&mode_matrix(theta, phi), table, out);
}

/// U into `u`, dU/dtheta into `d_theta`, dU/dphi into `d_phi` (all sector data).
pub fn d_matrix(
    theta: f64,
    phi: f64,
    table: &SectorTable,
    u: &mut [C],
    d_theta: &mut [C],
    d_phi: &mut [C],
) {
    let (s, c) = theta.sin_cos();
    let e = C::from_polar(1.0, phi);
    let dwt: W2 = [[C::new(-s, 0.0), -(e.conj() * c)], [e * c, C::new(-s, 0.0)]];
    let dwp: W2 = [[ZERO, I * e.conj() * s], [I * e * s, ZERO]];
    passive::matrix_with_grad(
        &mode_matrix(theta, phi),
        &[dwt, dwp],
        table,
        u,
        &mut [d_theta, d_phi],
    );
}
