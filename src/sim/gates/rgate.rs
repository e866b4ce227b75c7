//! Rgate(phi): phase rotation `exp(i phi n)`, diagonal.

use super::def::{ClosedForm, Ctx, Form, GateDef};
use super::I;
use num_complex::Complex64 as C;

/// `out[n] = e^{i phi n}`.
pub fn matrix(phi: f64, cutoff: usize, out: &mut [C]) {
    assert_eq!(out.len(), cutoff);
    for (n, o) in out.iter_mut().enumerate() {
        *o = C::from_polar(1.0, phi * n as f64);
    }
}

/// `d_phi[n] = i n e^{i phi n}` (diagonal of dU/dphi).
pub fn d_matrix(phi: f64, cutoff: usize, d_phi: &mut [C]) {
    assert_eq!(d_phi.len(), cutoff);
    for (n, o) in d_phi.iter_mut().enumerate() {
        *o = I * (n as f64) * C::from_polar(1.0, phi * n as f64);
    }
}

fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    matrix(a[0], x.c, u);
    if let Some(d) = d {
        d_matrix(a[0], x.c, d);
    }
}

/// Rgate(phi): diagonal, `dU/dphi = i N U` in closed form.
pub const RGATE: GateDef = GateDef {
    closed: &[Some(ClosedForm::Diagonal(|n| n as f64))],
    ..GateDef::new("Rgate", Form::Diag, build_def)
};
