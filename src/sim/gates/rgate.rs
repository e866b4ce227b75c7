//! Rgate(phi): phase rotation `exp(i phi n)`, diagonal.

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
