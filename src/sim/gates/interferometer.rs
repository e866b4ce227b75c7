//! Interferometer(U): a passive linear M-mode unitary, `a_out = U a_in` on coherent
//! amplitudes (so `Interferometer(B)` of a 2x2 BSgate mode matrix B equals that BSgate).
//!
//! Two modes: one exact passive gate ([`super::passive`]) — SF's Clements decomposition
//! on two modes is R * BS * R, and diagonal R commutes with truncation, so both are the exact
//! restriction. More modes: our own Givens nulling `G_K ... G_1 U = D` gives
//! `U = G_1^H ... G_K^H D`: phases first, then two-mode passive gates on neighbouring modes.
//! Each factor is exact, but truncation between factors depends on the decomposition, so for
//! M > 2 we agree with SF (Clements mesh) only where the cutoff does not bite.

use super::passive::W2;
use super::ZERO;
use crate::sim::run::Gate;
use crate::sim::SimError;
use num_complex::Complex64 as C;

/// One factor: a gate on indices into the interferometer's mode list.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Factor {
    pub gate: Gate,
    pub modes: [usize; 2],
}

/// Decompose the row-major `m x m` unitary `u` into factors in application order.
/// Errors if `u` is not unitary to 1e-6 (SF's tolerance).
pub fn decompose(u: &[C], m: usize) -> Result<Vec<Factor>, SimError> {
    if u.len() != m * m || m == 0 {
        return Err(SimError::BadOp(format!(
            "Interferometer: need a square {m}x{m} matrix, got {} entries",
            u.len()
        )));
    }
    for i in 0..m {
        for j in 0..m {
            let dot: C = (0..m).map(|k| u[k * m + i].conj() * u[k * m + j]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            if (dot - want).norm() > 1e-6 {
                return Err(SimError::BadOp(
                    "Interferometer: matrix is not unitary".into(),
                ));
            }
        }
    }
    if m == 1 {
        return Ok(vec![Factor {
            gate: Gate::Rgate { phi: u[0].arg() },
            modes: [0, 0],
        }]);
    }
    if m == 2 {
        let w: W2 = [[u[0], u[1]], [u[2], u[3]]];
        return Ok(vec![Factor {
            gate: Gate::Passive2 { w },
            modes: [0, 1],
        }]);
    }
    let mut a = u.to_vec();
    let mut givens: Vec<(usize, W2)> = Vec::new();
    for col in 0..m {
        for row in ((col + 1)..m).rev() {
            let x = a[(row - 1) * m + col];
            let y = a[row * m + col];
            let nrm = (x.norm_sqr() + y.norm_sqr()).sqrt();
            if y.norm() < 1e-15 {
                continue;
            }
            // G = [[x*/n, y*/n], [-y/n, x/n]] maps (x, y) to (n, 0).
            let g: W2 = [[x.conj() / nrm, y.conj() / nrm], [-y / nrm, x / nrm]];
            for k in 0..m {
                let p = a[(row - 1) * m + k];
                let q = a[row * m + k];
                a[(row - 1) * m + k] = g[0][0] * p + g[0][1] * q;
                a[row * m + k] = g[1][0] * p + g[1][1] * q;
            }
            givens.push((row - 1, g));
        }
    }
    let mut out = Vec::new();
    for i in 0..m {
        let phase = a[i * m + i].arg();
        if phase != 0.0 {
            out.push(Factor {
                gate: Gate::Rgate { phi: phase },
                modes: [i, 0],
            });
        }
    }
    for (r, g) in givens.iter().rev() {
        let gh: W2 = [
            [g[0][0].conj(), g[1][0].conj()],
            [g[0][1].conj(), g[1][1].conj()],
        ];
        if gh[0][1] == ZERO
            && gh[1][0] == ZERO
            && gh[0][0] == C::new(1.0, 0.0)
            && gh[1][1] == C::new(1.0, 0.0)
        {
            continue;
        }
        out.push(Factor {
            gate: Gate::Passive2 { w: gh },
            modes: [*r, r + 1],
        });
    }
    Ok(out)
}
