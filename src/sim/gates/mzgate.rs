//! MZgate(phi_in, phi_ex): the Mach-Zehnder interferometer, in n0+n1 sectors.
//!
//! SF 0.23 convention: `MZ = BS(pi/4, pi/2) R0(phi_in) BS(pi/4, pi/2) R0(phi_ex)` (rightmost
//! applied first, R0 = Rgate on the first mode). Built as one passive gate with mode matrix
//! `W = W_B diag(e^{i phi_in}, 1) W_B diag(e^{i phi_ex}, 1)`, so the truncated matrix is the
//! exact restriction of the full operator (not a product of truncated factors).

use super::def::{build_two, Ctx, Form, GateDef};
use super::passive::{self, W2};
use super::{bsgate, SectorTable, I, ZERO};
use num_complex::Complex64 as C;

fn mul(a: &W2, b: &W2) -> W2 {
    let mut r = [[ZERO; 2]; 2];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    r
}

fn diag0(z: C) -> W2 {
    [[z, ZERO], [ZERO, C::new(1.0, 0.0)]]
}

/// The mode matrix W(phi_in, phi_ex) and its two derivatives.
pub fn mode_matrix_with_grad(phi_in: f64, phi_ex: f64) -> (W2, W2, W2) {
    let wb = bsgate::mode_matrix(std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_2);
    let ei = C::from_polar(1.0, phi_in);
    let ee = C::from_polar(1.0, phi_ex);
    let dd = |z: C| [[z, ZERO], [ZERO, ZERO]];
    let w = mul(&mul(&mul(&wb, &diag0(ei)), &wb), &diag0(ee));
    let dwi = mul(&mul(&mul(&wb, &dd(I * ei)), &wb), &diag0(ee));
    let dwe = mul(&mul(&mul(&wb, &diag0(ei)), &wb), &dd(I * ee));
    (w, dwi, dwe)
}

/// Sector data of MZgate(phi_in, phi_ex) (table of kind `Sum`).
pub fn matrix(phi_in: f64, phi_ex: f64, table: &SectorTable, out: &mut [C]) {
    passive::matrix(&mode_matrix_with_grad(phi_in, phi_ex).0, table, out);
}

/// U into `u`, dU/dphi_in into `d_in`, dU/dphi_ex into `d_ex` (sector data).
pub fn d_matrix(
    phi_in: f64,
    phi_ex: f64,
    table: &SectorTable,
    u: &mut [C],
    d_in: &mut [C],
    d_ex: &mut [C],
) {
    let (w, dwi, dwe) = mode_matrix_with_grad(phi_in, phi_ex);
    passive::matrix_with_grad(&w, &[dwi, dwe], table, u, &mut [d_in, d_ex]);
}

fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    let (a0, a1, t) = (a[0], a[1], x.sum);
    build_two(
        u,
        d,
        |u| matrix(a0, a1, t, u),
        |u, d0, d1| d_matrix(a0, a1, t, u, d0, d1),
    )
}

/// MZgate(phi_in, phi_ex): one passive gate in n0 + n1 sectors.
pub const MZGATE: GateDef = GateDef::new("MZgate", Form::SectorSum, build_def);
