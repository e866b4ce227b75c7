//! Kgate(kappa): Kerr interaction `exp(i kappa n^2)`, diagonal.

use super::def::{ClosedForm, Ctx, Form, GateDef};
use super::I;
use num_complex::Complex64 as C;

/// `out[n] = e^{i kappa n^2}`.
pub fn matrix(kappa: f64, cutoff: usize, out: &mut [C]) {
    assert_eq!(out.len(), cutoff);
    for (n, o) in out.iter_mut().enumerate() {
        let n2 = (n * n) as f64;
        *o = C::from_polar(1.0, kappa * n2);
    }
}

/// `d_kappa[n] = i n^2 e^{i kappa n^2}` (diagonal of dU/dkappa).
pub fn d_matrix(kappa: f64, cutoff: usize, d_kappa: &mut [C]) {
    assert_eq!(d_kappa.len(), cutoff);
    for (n, o) in d_kappa.iter_mut().enumerate() {
        let n2 = (n * n) as f64;
        *o = I * n2 * C::from_polar(1.0, kappa * n2);
    }
}

fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    matrix(a[0], x.c, u);
    if let Some(d) = d {
        d_matrix(a[0], x.c, d);
    }
}

/// Kgate(kappa): diagonal, `dU/dkappa = i N^2 U` in closed form.
pub const KGATE: GateDef = GateDef {
    closed: &[Some(ClosedForm::Diagonal(|n| (n * n) as f64))],
    ..GateDef::new("Kgate", Form::Diag, build_def)
};
