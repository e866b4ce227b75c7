//! Vgate(gamma): the cubic phase gate as SF 0.23's Fock backend applies it.
//!
//! SF builds `x = a + a^+` (hbar = 2) as a *truncated* `cutoff x cutoff` matrix, cubes it, and
//! applies `expm(i gamma/6 x^3)` — cutoff-dependent, not the exact matrix elements of
//! `exp(i gamma x^3 / (3 hbar))`. We diagonalise the real symmetric `X3 = x^3 = V L V^T` once
//! per cutoff ([`VgateBasis`]) and form `U = V e^{i gamma L/6} V^T`,
//! `dU/dgamma = V (i L/6) e^{i gamma L/6} V^T`.

use super::{sq, ZERO};
use crate::sim::linalg::sym_eigen;
use num_complex::Complex64 as C;

/// The eigenbasis of the truncated x^3 at one cutoff.
#[derive(Clone, Debug)]
pub struct VgateBasis {
    pub cutoff: usize,
    vals: Vec<f64>,
    /// Row-major, column k = eigenvector k.
    vecs: Vec<f64>,
}

impl VgateBasis {
    pub fn new(cutoff: usize) -> Self {
        let c = cutoff;
        let mut x = vec![0.0; c * c];
        for n in 1..c {
            x[(n - 1) * c + n] = sq(n);
            x[n * c + n - 1] = sq(n);
        }
        let mul = |a: &[f64], b: &[f64]| {
            let mut r = vec![0.0; c * c];
            for i in 0..c {
                for k in 0..c {
                    let aik = a[i * c + k];
                    if aik != 0.0 {
                        for j in 0..c {
                            r[i * c + j] += aik * b[k * c + j];
                        }
                    }
                }
            }
            r
        };
        let x3 = mul(&mul(&x, &x), &x);
        let (vals, vecs) = sym_eigen(c, &x3);
        VgateBasis { cutoff, vals, vecs }
    }

    fn spectral(&self, f: impl Fn(f64) -> C, out: &mut [C]) {
        let c = self.cutoff;
        assert_eq!(out.len(), c * c);
        out.fill(ZERO);
        for k in 0..c {
            let w = f(self.vals[k]);
            for i in 0..c {
                let vik = w * self.vecs[i * c + k];
                for j in 0..c {
                    out[i * c + j] += vik * self.vecs[j * c + k];
                }
            }
        }
    }
}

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
