//! The Gaussian(V, r) preparation as SF 0.23's Fock backends run it (`Gaussian._decompose`,
//! hbar = 2): the Williamson decomposition `V = S Db S^T` (Db = diag(nu, nu), S symplectic),
//! then per mode Vac / Thermal((nu_i - 1) / 2), GaussianTransform(S) (with `vacuum` when the
//! state is pure), and Xgate(r_x) / Zgate(r_p) displacements; with SF's three shortcuts:
//! a pure diagonal V is Squeezed(|ln V_xx| / 2, 0) per mode, a pure per-mode block-diagonal V
//! is Squeezed(|acosh(tr v / 2)| / 2, atan(2 v_xp / (v_xx - v_pp))) per mode, a mixed diagonal
//! V with equal x and p variances is Thermal((V_xx - 1) / 2) per mode.
//!
//! SF's Williamson orders the symplectic eigenvalues as LAPACK's real Schur form returns them;
//! here they come in decreasing order (mode 0 gets the largest). Both are the same exact
//! state; under truncation a different order may differ where the cutoff bites.

use crate::sim::gates::dgate;
use crate::sim::gates::gaussian_transform::{self, symplectic_error};
use crate::sim::gates::interferometer::Factor;
use crate::sim::linalg::{matmul, sym_eigen, sym_fn, transpose};
use crate::sim::SimError;
use crate::sim::{Gate, Prep};
use num_complex::Complex64 as C;

/// SF's `_decomposition_tol`.
const DROP_TOL: f64 = 1e-13;

/// One step of the preparation, modes indexing the op's mode list.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// Replace the mode by a pure one-mode state.
    Prep { mode: usize, prep: Prep },
    /// Replace the mode by a thermal state of mean photon number `nbar`.
    Thermal { mode: usize, nbar: f64 },
    /// A gate (GaussianTransform factor or displacement).
    Gate(Factor),
}

fn err(why: String) -> SimError {
    SimError::BadOp(format!("Gaussian: {why}"))
}

/// Williamson decomposition of a real symmetric positive definite `2n x 2n` `v` (xxpp):
/// returns `(nu, S)` with `v = S diag(nu, nu) S^T`, S symplectic, nu decreasing.
///
/// `M = V^{-1/2} Omega V^{-1/2}` is antisymmetric with eigenvalues `+-i lambda_k`,
/// `lambda_k = 1 / nu_k`; for each eigenvector e of `M^T M` (eigenvalue lambda^2) not yet
/// spanned, `f = M^T e / lambda` completes the real Schur block `[[0, lambda], [-lambda, 0]]`
/// on (e, f). With `K = [e_1..e_n, f_1..f_n]`, `S = V^{1/2} K Db^{-1/2}`.
pub fn williamson(n: usize, v: &[f64]) -> Result<(Vec<f64>, Vec<f64>), SimError> {
    let d = 2 * n;
    let (vals, _) = sym_eigen(d, v);
    if let Some(x) = vals.iter().find(|&&x| x.is_nan() || x <= 0.0) {
        return Err(err(format!(
            "covariance matrix is not positive definite (eigenvalue {x:e})"
        )));
    }
    let mut omega = vec![0.0; d * d];
    for i in 0..n {
        omega[i * d + n + i] = 1.0;
        omega[(n + i) * d + i] = -1.0;
    }
    let vm12 = sym_fn(d, v, |x| 1.0 / x.sqrt());
    let m = matmul(d, &vm12, &matmul(d, &omega, &vm12));
    let mt = transpose(d, &m);
    let (lam2, ev) = sym_eigen(d, &matmul(d, &mt, &m));
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| lam2[a].total_cmp(&lam2[b]));
    let mut es: Vec<Vec<f64>> = Vec::new();
    let mut fs: Vec<Vec<f64>> = Vec::new();
    let mut lams = Vec::new();
    for &k in &order {
        if es.len() == n {
            break;
        }
        let mut e: Vec<f64> = (0..d).map(|r| ev[r * d + k]).collect();
        for b in es.iter().chain(fs.iter()) {
            let dot: f64 = e.iter().zip(b).map(|(x, y)| x * y).sum();
            for (x, y) in e.iter_mut().zip(b) {
                *x -= dot * y;
            }
        }
        let nrm = e.iter().map(|x| x * x).sum::<f64>().sqrt();
        if nrm < 0.5 {
            continue;
        }
        e.iter_mut().for_each(|x| *x /= nrm);
        let mut f: Vec<f64> = (0..d)
            .map(|r| (0..d).map(|c| mt[r * d + c] * e[c]).sum())
            .collect();
        let lam = f.iter().map(|x| x * x).sum::<f64>().sqrt();
        if lam <= 0.0 || !lam.is_finite() {
            return Err(err("degenerate covariance matrix".into()));
        }
        f.iter_mut().for_each(|x| *x /= lam);
        es.push(e);
        fs.push(f);
        lams.push(lam);
    }
    if es.len() != n {
        return Err(err("could not find the symplectic eigenvectors".into()));
    }
    let nu: Vec<f64> = lams.iter().map(|l| 1.0 / l).collect();
    let vh = sym_fn(d, v, f64::sqrt);
    let mut s = vec![0.0; d * d];
    for r in 0..d {
        for j in 0..n {
            let scale = 1.0 / nu[j].sqrt();
            s[r * d + j] = (0..d).map(|c| vh[r * d + c] * es[j][c]).sum::<f64>() * scale;
            s[r * d + n + j] = (0..d).map(|c| vh[r * d + c] * fs[j][c]).sum::<f64>() * scale;
        }
    }
    Ok((nu, s))
}

/// Gaussian(V, r) on `m` modes as SF decomposes it. `v` is the row-major `2m x 2m` covariance
/// (hbar = 2, xxpp), `r` the `2m` means (empty: zero); `tol` is SF's (default 1e-6) for the
/// symmetry and purity (`|det V - 1| < tol`) tests.
pub fn decompose(v: &[C], r: &[f64], m: usize, tol: f64) -> Result<Vec<Step>, SimError> {
    let d = 2 * m;
    if m == 0 || v.len() != d * d {
        return Err(err(format!(
            "needs a {d}x{d} covariance matrix on {m} mode(s), got {} entries",
            v.len()
        )));
    }
    if !r.is_empty() && r.len() != d {
        return Err(err(format!(
            "vector of means must have {d} entries, got {}",
            r.len()
        )));
    }
    if let Some(z) = v.iter().find(|z| z.im.abs() > 1e-12 || !z.re.is_finite()) {
        return Err(err(format!("covariance must be real and finite, has {z}")));
    }
    let vr: Vec<f64> = v.iter().map(|z| z.re).collect();
    let asym = (0..d * d)
        .map(|k| (vr[k] - vr[(k % d) * d + k / d]).powi(2))
        .sum::<f64>()
        .sqrt();
    if asym >= tol {
        return Err(err("covariance matrix is not symmetric".into()));
    }
    let (nu, s) = williamson(m, &vr)?;
    let (vals, _) = sym_eigen(d, &vr);
    let det: f64 = vals.iter().product();
    let pure = (det - 1.0).abs() < tol;
    let at = |i: usize, j: usize| vr[i * d + j];
    let is_diag = (0..d * d).all(|k| k / d == k % d || vr[k] == 0.0);
    // Per-mode 2x2 blocks (x_i, p_i) hold everything that is non-zero.
    let is_block_diag = !is_diag
        && (0..d * d).all(|k| {
            let (i, j) = (k / d, k % d);
            i % m == j % m || vr[k] == 0.0
        });
    let mut out = Vec::new();
    if pure && is_diag {
        for i in 0..m {
            let x = at(i, i);
            let prep = if (x - 1.0).abs() >= DROP_TOL {
                // SF: Squeezed(|ln V_xx / 2|, 0), whichever quadrature is squeezed.
                Prep::Squeezed {
                    r: (x.ln() / 2.0).abs(),
                    phi: 0.0,
                }
            } else {
                Prep::Vacuum
            };
            out.push(Step::Prep { mode: i, prep });
        }
    } else if pure && is_block_diag {
        for i in 0..m {
            let (a, b, c) = (at(i, i), at(i, m + i), at(m + i, m + i));
            // SF tests `v - I < tol` element-wise (not |v - I|).
            let near_id = a - 1.0 < DROP_TOL && b < DROP_TOL && c - 1.0 < DROP_TOL;
            let prep = if near_id {
                Prep::Vacuum
            } else {
                Prep::Squeezed {
                    r: ((a + c) / 2.0).acosh().abs() / 2.0,
                    phi: (2.0 * b / (a - c)).atan(),
                }
            };
            out.push(Step::Prep { mode: i, prep });
        }
    } else if !pure && is_diag && (0..m).all(|i| at(i, i) == at(m + i, m + i)) {
        for i in 0..m {
            let nbar = 0.5 * (at(i, i) - 1.0);
            out.push(if nbar >= DROP_TOL {
                Step::Thermal { mode: i, nbar }
            } else {
                Step::Prep {
                    mode: i,
                    prep: Prep::Vacuum,
                }
            });
        }
    } else {
        for (i, &x) in nu.iter().enumerate() {
            let nbar = 0.5 * (x - 1.0);
            out.push(if !pure && nbar.abs() >= DROP_TOL {
                Step::Thermal {
                    mode: i,
                    nbar: nbar.max(0.0),
                }
            } else {
                Step::Prep {
                    mode: i,
                    prep: Prep::Vacuum,
                }
            });
        }
        if symplectic_error(m, &s) >= 1e-8 {
            return Err(err(
                "Williamson decomposition failed (S not symplectic)".into()
            ));
        }
        let sc: Vec<C> = s.iter().map(|&x| C::new(x, 0.0)).collect();
        let f =
            gaussian_transform::decompose(&sc, m, pure, 1e-10).map_err(|e| err(format!("{e}")))?;
        out.extend(f.into_iter().map(Step::Gate));
    }
    // Xgate(x) = Dgate(x / 2, 0), Zgate(p) = Dgate(p / 2, pi / 2) (hbar = 2).
    for (half, phi) in [(0, 0.0), (1, std::f64::consts::FRAC_PI_2)] {
        for i in 0..m {
            let u = r.get(half * m + i).copied().unwrap_or(0.0);
            if u != 0.0 {
                out.push(Step::Gate(Factor {
                    gate: Gate::new(&dgate::DGATE, &[u / 2.0, phi]),
                    modes: [i, 0],
                }));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn williamson_reconstructs_covariance() {
        // V = S0 diag(nu) S0^T for a symplectic S0 (squeezer + beamsplitter + rotation).
        let n = 2;
        let d = 4;
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        // BS(0.6) in xxpp, then Sgate(0.3) on mode 0, then Rgate(0.4) on mode 1.
        let bs = vec![
            c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c,
        ];
        let mut sq = vec![0.0; 16];
        for (k, x) in [(-0.3f64).exp(), 1.0, 0.3f64.exp(), 1.0].iter().enumerate() {
            sq[k * d + k] = *x;
        }
        let (cr, sr) = (0.4f64.cos(), 0.4f64.sin());
        let mut rot = vec![0.0; 16];
        for k in 0..4 {
            rot[k * d + k] = 1.0;
        }
        rot[d + 1] = cr;
        rot[d + 3] = -sr;
        rot[3 * d + 1] = sr;
        rot[3 * d + 3] = cr;
        let s0 = matmul(d, &rot, &matmul(d, &sq, &bs));
        let nu0 = [1.7, 1.2];
        let mut db = vec![0.0; 16];
        for i in 0..n {
            db[i * d + i] = nu0[i];
            db[(n + i) * d + n + i] = nu0[i];
        }
        let v = matmul(d, &s0, &matmul(d, &db, &transpose(d, &s0)));
        let (nu, sw) = williamson(n, &v).unwrap();
        assert!(
            (nu[0] - 1.7).abs() < 1e-10 && (nu[1] - 1.2).abs() < 1e-10,
            "{nu:?}"
        );
        assert!(symplectic_error(n, &sw) < 1e-10);
        let mut dn = vec![0.0; 16];
        for i in 0..n {
            dn[i * d + i] = nu[i];
            dn[(n + i) * d + n + i] = nu[i];
        }
        let back = matmul(d, &sw, &matmul(d, &dn, &transpose(d, &sw)));
        for k in 0..16 {
            assert!((back[k] - v[k]).abs() < 1e-10, "{k}");
        }
    }

    /// The general (mixed, correlated) case prepared on the density matrix at a cutoff where
    /// truncation is negligible reproduces V's per-mode variances and the means.
    #[test]
    fn prepared_state_has_the_covariance() {
        use crate::sim::dm::{run_dm, SimOp};
        use crate::sim::observe::mode_stats_dm;
        let (n, d) = (2, 4);
        // V = S0 diag(nu, nu) S0^T, S0 = Sgate(0.2) on mode 1 then BS(0.5): mixed, pure, and
        // mixed with equal symplectic eigenvalues (all the general, correlated case).
        let (c, s) = (0.5f64.cos(), 0.5f64.sin());
        let bs = vec![
            c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c,
        ];
        let mut sq = vec![0.0; 16];
        for (k, x) in [1.0, (-0.2f64).exp(), 1.0, 0.2f64.exp()].iter().enumerate() {
            sq[k * d + k] = *x;
        }
        let s0 = matmul(d, &bs, &sq);
        for nu in [[1.3, 1.1], [1.0, 1.0], [1.5, 1.5]] {
            let mut db = vec![0.0; 16];
            for k in 0..d {
                db[k * d + k] = nu[k % n];
            }
            let v = matmul(d, &s0, &matmul(d, &db, &transpose(d, &s0)));
            let means = vec![0.3, 0.0, 0.0, -0.2];
            let op = SimOp {
                name: "Gaussian".into(),
                params: means.clone(),
                array: Some(v.iter().map(|&x| C::new(x, 0.0)).collect()),
                modes: vec![0, 1],
            };
            let dm = run_dm(&[op], n, 22).unwrap();
            assert!((dm.trace() - 1.0).abs() < 1e-8, "{nu:?}: {}", dm.trace());
            for i in 0..n {
                let st = mode_stats_dm(&dm, i);
                let (vx, vp) = (v[i * d + i], v[(n + i) * d + n + i]);
                assert!((st.var_x - vx).abs() < 1e-7, "{nu:?} {i} {st:?}");
                assert!((st.var_p - vp).abs() < 1e-7, "{nu:?} {i} {st:?}");
                assert!((st.mean_x - means[i]).abs() < 1e-8, "{i} {st:?}");
                assert!((st.mean_p - means[n + i]).abs() < 1e-8, "{i} {st:?}");
            }
        }
    }

    #[test]
    fn shortcuts_and_errors() {
        let cv = |x: &[f64]| x.iter().map(|&a| C::new(a, 0.0)).collect::<Vec<_>>();
        // Pure diagonal: squeezed x on mode 0, vacuum on mode 1.
        let v = cv(&[
            0.5, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ]);
        let st = decompose(&v, &[], 2, 1e-6).unwrap();
        assert!(matches!(
            st[0],
            Step::Prep {
                mode: 0,
                prep: Prep::Squeezed { .. }
            }
        ));
        assert!(matches!(
            st[1],
            Step::Prep {
                mode: 1,
                prep: Prep::Vacuum
            }
        ));
        // Thermal diagonal with a displacement.
        let v = cv(&[3.0, 0.0, 0.0, 3.0]);
        let st = decompose(&v, &[0.4, 0.0], 1, 1e-6).unwrap();
        assert!(matches!(st[0], Step::Thermal { mode: 0, nbar } if (nbar - 1.0).abs() < 1e-15));
        assert!(
            matches!(st[1], Step::Gate(Factor { gate, .. }) if gate.name() == "Dgate" && gate.args()[0] == 0.2)
        );
        // Not positive definite / not symmetric / bad shape.
        assert!(decompose(&cv(&[-1.0, 0.0, 0.0, 1.0]), &[], 1, 1e-6).is_err());
        assert!(decompose(&cv(&[1.0, 0.5, 0.0, 1.0]), &[], 1, 1e-6).is_err());
        assert!(decompose(&cv(&[1.0, 0.0, 0.0]), &[], 1, 1e-6).is_err());
    }
}
