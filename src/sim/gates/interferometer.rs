//! Interferometer(U): a passive linear M-mode unitary, `a_out = U a_in` on coherent
//! amplitudes (so `Interferometer(B)` of a 2x2 BSgate mode matrix B equals that BSgate).
//!
//! Two modes: one exact passive gate ([`super::passive`]) — SF's Clements decomposition
//! on two modes is R * BS * R, and diagonal R commutes with truncation, so both are the exact
//! restriction. More modes: SF 0.23's own `rectangular` (Clements) mesh, gate for gate
//! (Rgate, BSgate(theta, 0)), so truncation between the factors is the same as SF's.
use super::gate::Gate;
use super::passive::W2;
use super::ZERO;
use super::{bsgate, rgate};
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
            gate: Gate::new(&rgate::RGATE, &[u[0].arg()]),
            modes: [0, 0],
        }]);
    }
    if m == 2 {
        let w: W2 = [[u[0], u[1]], [u[2], u[3]]];
        return Ok(vec![Factor {
            gate: Gate::passive2(&w),
            modes: [0, 1],
        }]);
    }
    Ok(clements(u, m))
}

/// SF's `_decomposition_tol`: angles below it are zero, phases within it of 1 are dropped.
const DROP_TOL: f64 = 1e-13;

/// Clements T(m, n, theta, phi) (Clements et al. 2016, Eq. 1) on an `nm x nm` matrix, as the
/// 2x2 block `[[e^{i phi} cos, -sin], [e^{i phi} sin, cos]]` on rows/columns (m, n).
fn t_block(theta: f64, phi: f64) -> W2 {
    let (s, c) = theta.sin_cos();
    let e = C::from_polar(1.0, phi);
    [[e * c, C::new(-s, 0.0)], [e * s, C::new(c, 0.0)]]
}

/// SF 0.23's `rectangular` (Clements) mesh and `Interferometer._decompose` command list:
/// `D = T_k..T_1 U T^-1_1..T^-1_j` by alternately nulling with `T^-1` from the right
/// (`nullTi`: r = U[m,n] / U[m,n+1]) and `T` from the left (`nullT`: r = -U[n,m] / U[n-1,m]),
/// theta = atan|r|, phi = arg r. So `U = T_1^H..T_k^H D T_j..T_1`, applied as: each right
/// factor T = BS(theta, 0) R_n(phi) (Rgate then BSgate), the phases D (Rgate(arg d mod 2 pi)),
/// then each left factor reversed as T^H = R_n(-phi) BS(-theta, 0). Angles below 1e-13 are
/// zero and zero-angle gates dropped (SF's drop_identity); U = I to 1e-13 gives no gates.
fn clements(u: &[C], m: usize) -> Vec<Factor> {
    let identity = (0..m * m).all(|k| {
        let want = if k / m == k % m { 1.0 } else { 0.0 };
        (u[k] - want).norm() <= DROP_TOL
    });
    if identity {
        return Vec::new();
    }
    let mut a = u.to_vec();
    let at = |a: &[C], i: usize, j: usize| a[i * m + j];
    let angle = |r: Option<C>| -> (f64, f64) {
        match r {
            None => (0.0, 0.0),
            Some(r) if !r.is_finite() => (std::f64::consts::FRAC_PI_2, 0.0),
            Some(r) => (r.norm().atan(), r.arg()),
        }
    };
    let mut right: Vec<(usize, f64, f64)> = Vec::new();
    let mut left: Vec<(usize, f64, f64)> = Vec::new();
    for (k, i) in (0..m - 1).rev().enumerate() {
        if k % 2 == 0 {
            for j in (0..m - 1 - i).rev() {
                let (row, col) = (i + j + 1, j);
                let r = if at(&a, row, col) == ZERO {
                    None
                } else if at(&a, row, col + 1) == ZERO {
                    Some(C::new(f64::INFINITY, 0.0))
                } else {
                    Some(at(&a, row, col) / at(&a, row, col + 1))
                };
                let (th, ph) = angle(r);
                // a <- a Ti, Ti = T(theta, -phi)^T on columns (col, col + 1).
                let t = t_block(th, -ph);
                for x in 0..m {
                    let p = a[x * m + col];
                    let q = a[x * m + col + 1];
                    a[x * m + col] = p * t[0][0] + q * t[0][1];
                    a[x * m + col + 1] = p * t[1][0] + q * t[1][1];
                }
                right.push((col, th, ph));
            }
        } else {
            for j in 0..m - 1 - i {
                let (row, col) = (i + j + 1, j);
                let r = if at(&a, row, col) == ZERO {
                    None
                } else if at(&a, row - 1, col) == ZERO {
                    Some(C::new(f64::INFINITY, 0.0))
                } else {
                    Some(-at(&a, row, col) / at(&a, row - 1, col))
                };
                let (th, ph) = angle(r);
                // a <- T a on rows (row - 1, row).
                let t = t_block(th, ph);
                for x in 0..m {
                    let p = a[(row - 1) * m + x];
                    let q = a[row * m + x];
                    a[(row - 1) * m + x] = t[0][0] * p + t[0][1] * q;
                    a[row * m + x] = t[1][0] * p + t[1][1] * q;
                }
                left.push((row - 1, th, ph));
            }
        }
    }
    let clip = |x: f64| if x.abs() >= DROP_TOL { x } else { 0.0 };
    let mut out = Vec::new();
    for &(n, th, ph) in &right {
        let (th, ph) = (clip(th), clip(ph));
        if ph != 0.0 {
            out.push(Factor {
                gate: Gate::new(&rgate::RGATE, &[ph]),
                modes: [n, 0],
            });
        }
        if th != 0.0 {
            out.push(Factor {
                gate: Gate::new(&bsgate::BSGATE, &[th, 0.0]),
                modes: [n, n + 1],
            });
        }
    }
    for i in 0..m {
        let d = a[i * m + i];
        if (d - 1.0).norm() >= DROP_TOL {
            let q = d.arg().rem_euclid(2.0 * std::f64::consts::PI);
            if q != 0.0 {
                out.push(Factor {
                    gate: Gate::new(&rgate::RGATE, &[q]),
                    modes: [i, 0],
                });
            }
        }
    }
    for &(n, th, ph) in left.iter().rev() {
        let (th, ph) = (clip(th), clip(ph));
        if th != 0.0 {
            out.push(Factor {
                gate: Gate::new(&bsgate::BSGATE, &[-th, 0.0]),
                modes: [n, n + 1],
            });
        }
        if ph != 0.0 {
            out.push(Factor {
                gate: Gate::new(&rgate::RGATE, &[-ph]),
                modes: [n, 0],
            });
        }
    }
    out
}
