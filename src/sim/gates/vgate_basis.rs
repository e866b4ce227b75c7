//! The eigenbasis of the truncated `x^3` at one cutoff ([`VgateBasis`]), from which the Vgate
//! of [`super::vgate`] is built (`U = V e^{i gamma L/6} V^T`), made once per cutoff by whoever
//! builds Vgates.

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

    pub(crate) fn spectral(&self, f: impl Fn(f64) -> C, out: &mut [C]) {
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
