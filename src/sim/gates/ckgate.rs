//! CKgate(kappa): cross-Kerr interaction `exp(i kappa n0 n1)`, diagonal on two modes.
//! Stored as `out[n0 * c + n1]` (apply with `apply::apply_diag2`).

use super::I;
use num_complex::Complex64 as C;

/// `out[n0 * c + n1] = e^{i kappa n0 n1}`.
pub fn matrix(kappa: f64, cutoff: usize, out: &mut [C]) {
    assert_eq!(out.len(), cutoff * cutoff);
    for n0 in 0..cutoff {
        for n1 in 0..cutoff {
            out[n0 * cutoff + n1] = C::from_polar(1.0, kappa * (n0 * n1) as f64);
        }
    }
}

/// `d_kappa[n0 * c + n1] = i n0 n1 e^{i kappa n0 n1}`.
pub fn d_matrix(kappa: f64, cutoff: usize, d_kappa: &mut [C]) {
    assert_eq!(d_kappa.len(), cutoff * cutoff);
    for n0 in 0..cutoff {
        for n1 in 0..cutoff {
            let k = (n0 * n1) as f64;
            d_kappa[n0 * cutoff + n1] = I * k * C::from_polar(1.0, kappa * k);
        }
    }
}
