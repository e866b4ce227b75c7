//! GaussianTransform(S): a real 2N x 2N symplectic S (xxpp ordering) as SF 0.23's Fock
//! backends run it — the Bloch-Messiah decomposition `S = O1 Z O2`,
//! `Z = diag(s_1..s_N, 1/s_1..1/s_N)`, applied as Interferometer(U2), Sgate(-ln s_i, 0) on
//! mode i, Interferometer(U1), with `U_k = X_k + i P_k` from `O_k = [[X, -P], [P, X]]`.
//! A passive S (`|S S^T - I| <= 1e-13`) is the single Interferometer(X + i P) of S itself.
//!
//! The decomposition follows SF's `bloch_messiah` step by step (left polar `S = sigma u`,
//! `sigma = (S S^T)^{1/2}`; eigenvectors of sigma by decreasing eigenvalue, the N largest first
//! and the N smallest reversed, so that column N + i holds 1/s_i; then the second-half columns
//! made `Omega^T` of the first half so that `O1^T Omega O1 = Omega`; `O2 = Z^-1 O1^T S`).
//! Eigenvector signs (and bases of degenerate groups) are a free choice in both SF (LAPACK)
//! and here: they change U1 by column phases `U1 D`, which is the same operator on the squeezed
//! modes (D = +-1 commutes with squeezing) but may be truncated differently by the
//! interferometer mesh on three or more modes (not so for the corpus programs: every sign
//! choice gives the same observables to 1e-15 there).
use super::gate::Gate;
use super::interferometer::{self, Factor};
use super::sgate;
use crate::sim::linalg::{matmul, sym_eigen, transpose};
use crate::sim::SimError;
use num_complex::Complex64 as C;

/// SF's `_decomposition_tol`: the passive test and dropped (s = 1) squeezers.
const DROP_TOL: f64 = 1e-13;

/// Bloch-Messiah factors of a real row-major `2n x 2n` symplectic `s`.
#[derive(Clone, Debug, PartialEq)]
pub struct BlochMessiah {
    /// Orthogonal symplectic O1 (applied last), row-major 2n x 2n.
    pub o1: Vec<f64>,
    /// The squeezing factors s_1 >= .. >= s_n >= 1 (Z = diag(s, 1/s)).
    pub s: Vec<f64>,
    /// Orthogonal symplectic O2 (applied first).
    pub o2: Vec<f64>,
}

fn err(why: String) -> SimError {
    SimError::BadOp(format!("GaussianTransform: {why}"))
}

/// The symplectic form `Omega = [[0, I], [-I, 0]]` (xxpp), row-major.
fn omega(n: usize) -> Vec<f64> {
    let d = 2 * n;
    let mut w = vec![0.0; d * d];
    for i in 0..n {
        w[i * d + n + i] = 1.0;
        w[(n + i) * d + i] = -1.0;
    }
    w
}

/// `Omega^T v` for `Omega = [[0, I], [-I, 0]]`: `(x, p) -> (-p, x)`.
fn omega_t(n: usize, v: &[f64]) -> Vec<f64> {
    (0..2 * n)
        .map(|r| if r < n { -v[n + r] } else { v[r - n] })
        .collect()
}

fn frob_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn identity(d: usize) -> Vec<f64> {
    (0..d * d)
        .map(|k| if k / d == k % d { 1.0 } else { 0.0 })
        .collect()
}

/// `|S^T Omega S - Omega|_F`.
pub fn symplectic_error(n: usize, s: &[f64]) -> f64 {
    let d = 2 * n;
    let w = omega(n);
    let sw = matmul(d, &transpose(d, s), &matmul(d, &w, s));
    frob_diff(&sw, &w)
}

/// SF's `bloch_messiah(S, tol)`: errors if `|S^T Omega S - Omega|_F >= tol`. When S is
/// orthogonal to `tol` it returns `(S, 1, I)` as SF does.
pub fn bloch_messiah(n: usize, s: &[f64], tol: f64) -> Result<BlochMessiah, SimError> {
    let d = 2 * n;
    let e = symplectic_error(n, s);
    if e.is_nan() || e >= tol {
        return Err(err(format!(
            "matrix is not symplectic (|S^T Omega S - Omega| = {e:.3e}, tol {tol:.0e})"
        )));
    }
    let st = transpose(d, s);
    if frob_diff(&matmul(d, &st, s), &identity(d)) < tol {
        return Ok(BlochMessiah {
            o1: s.to_vec(),
            s: vec![1.0; n],
            o2: identity(d),
        });
    }
    // sigma = (S S^T)^{1/2} shares the eigenvectors of S S^T; its eigenvalues are sqrt(lambda).
    let (lam, v) = sym_eigen(d, &matmul(d, s, &st));
    let vals: Vec<f64> = lam.iter().map(|&l| l.max(0.0).sqrt()).collect();
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| vals[b].total_cmp(&vals[a]).then(b.cmp(&a)));
    // Column permutation [0..n, 2n-1, .., n] of the decreasing order.
    let perm: Vec<usize> = (0..n)
        .map(|i| order[i])
        .chain((n..d).rev().map(|i| order[i]))
        .collect();
    let mut o1 = vec![0.0; d * d];
    for (c, &k) in perm.iter().enumerate() {
        for r in 0..d {
            o1[r * d + c] = v[r * d + k];
        }
    }
    let sv: Vec<f64> = (0..n).map(|i| vals[perm[i]]).collect();
    // SF: per group G of equal s (9 decimals), SVD of x = (O1^T Omega O1)[G, n + G] rotates the
    // columns n + G so that O1 becomes symplectic. For s != 1 the s-eigenspace is isotropic
    // (Omega sigma = sigma^-1 Omega) and x is orthogonal, so that is the same as setting
    // column n + j to Omega^T (column j): O e_{n+j} = Omega^T O e_j for orthogonal symplectic O.
    // For s = 1 the 2k eigenvectors of eigenvalue 1 are an Omega-invariant space, split
    // arbitrarily by the sort: pick an isotropic half by Gram-Schmidt against the chosen
    // columns and their Omega^T images (SF's SVD does not, and may then fail).
    let key = |x: f64| (x * 1e9).round();
    let ones: Vec<usize> = (0..n).filter(|&i| key(sv[i]) == key(1.0)).collect();
    if !ones.is_empty() {
        let mut pool: Vec<Vec<f64>> = Vec::new();
        for &i in &ones {
            for c in [i, n + i] {
                pool.push((0..d).map(|r| o1[r * d + c]).collect());
            }
        }
        let mut chosen: Vec<Vec<f64>> = Vec::new();
        for w in pool {
            if chosen.len() == ones.len() {
                break;
            }
            let mut e = w;
            for _ in 0..2 {
                for b in chosen.iter().flat_map(|e| [e.clone(), omega_t(n, e)]) {
                    let dot: f64 = e.iter().zip(&b).map(|(x, y)| x * y).sum();
                    e.iter_mut().zip(&b).for_each(|(x, y)| *x -= dot * y);
                }
            }
            let nrm = e.iter().map(|x| x * x).sum::<f64>().sqrt();
            if nrm > 1e-3 {
                e.iter_mut().for_each(|x| *x /= nrm);
                chosen.push(e);
            }
        }
        if chosen.len() != ones.len() {
            return Err(err(
                "Bloch-Messiah: no isotropic basis of the s = 1 space".into()
            ));
        }
        for (&i, e) in ones.iter().zip(&chosen) {
            for (r, x) in e.iter().enumerate() {
                o1[r * d + i] = *x;
            }
        }
    }
    for j in 0..n {
        let e: Vec<f64> = (0..d).map(|r| o1[r * d + j]).collect();
        for (r, x) in omega_t(n, &e).into_iter().enumerate() {
            o1[r * d + n + j] = x;
        }
    }
    // O2 = Z^-1 O1^T S.
    let mut o2 = matmul(d, &transpose(d, &o1), s);
    for i in 0..n {
        for j in 0..d {
            o2[i * d + j] /= sv[i];
            o2[(n + i) * d + j] *= sv[i];
        }
    }
    Ok(BlochMessiah { o1, s: sv, o2 })
}

/// `U = X + i P` from the first n columns of an orthogonal symplectic `O = [[X, -P], [P, X]]`.
pub fn passive_unitary(n: usize, o: &[f64]) -> Vec<C> {
    let d = 2 * n;
    (0..n * n)
        .map(|k| {
            let (i, j) = (k / n, k % n);
            C::new(o[i * d + j], o[(n + i) * d + j])
        })
        .collect()
}

/// GaussianTransform(S) on `m` modes as factors in application order (mode indices into the
/// op's mode list): Interferometer(U2) (left out when `vacuum`), the squeezers
/// Sgate(-|ln s_i|, arg ln s_i) on mode i (dropped where |s_i - 1| < 1e-13), Interferometer(U1).
pub fn decompose(s: &[C], m: usize, vacuum: bool, tol: f64) -> Result<Vec<Factor>, SimError> {
    let d = 2 * m;
    if m == 0 || s.len() != d * d {
        return Err(err(format!(
            "needs a real {d}x{d} matrix on {m} mode(s), got {} entries",
            s.len()
        )));
    }
    if let Some(z) = s.iter().find(|z| z.im.abs() > 1e-12 || !z.re.is_finite()) {
        return Err(err(format!(
            "matrix must be real and finite, has entry {z}"
        )));
    }
    let sr: Vec<f64> = s.iter().map(|z| z.re).collect();
    let sst = matmul(d, &sr, &transpose(d, &sr));
    let active = frob_diff(&sst, &identity(d)) > DROP_TOL;
    let interf = |u: &[C]| {
        interferometer::decompose(u, m).map_err(|e| err(format!("interferometer factor: {e}")))
    };
    let mut out = Vec::new();
    if !active {
        // SF checks nothing here but the interferometer's unitarity; reject a non-symplectic
        // orthogonal S (e.g. a reflection) clearly.
        let e = symplectic_error(m, &sr);
        if e.is_nan() || e >= 1e-6 {
            return Err(err(format!(
                "matrix is not symplectic (|S^T Omega S - Omega| = {e:.3e})"
            )));
        }
        if !vacuum {
            out.extend(interf(&passive_unitary(m, &sr))?);
        }
        return Ok(out);
    }
    let bm = bloch_messiah(m, &sr, tol)?;
    if !vacuum {
        out.extend(interf(&passive_unitary(m, &bm.o2))?);
    }
    for (i, &x) in bm.s.iter().enumerate() {
        if (x - 1.0).abs() >= DROP_TOL {
            // SF: Sgate(-|ln s|, arg ln s): s > 1 anti-squeezes x (Sgate(r) is diag(e^-r, e^r)).
            let l = x.ln();
            let phi = if l < 0.0 { std::f64::consts::PI } else { 0.0 };
            out.push(Factor {
                gate: Gate::new(&sgate::SGATE, &[-l.abs(), phi]),
                modes: [i, 0],
            });
        }
    }
    out.extend(interf(&passive_unitary(m, &bm.o1))?);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::gates::{bsgate, passive, rgate};

    /// Symplectic matrix of a factor on n modes (xxpp): Rgate, BSgate(theta, 0), Sgate(r, 0).
    fn factor_symplectic(n: usize, f: &Factor) -> Vec<f64> {
        let d = 2 * n;
        let mut m = identity(d);
        let mut set = |i: usize, j: usize, v: f64| m[i * d + j] = v;
        let a = f.gate.args();
        match f.gate.name() {
            "Rgate" => {
                let phi = a[0];
                let (s, c) = phi.sin_cos();
                let a = f.modes[0];
                set(a, a, c);
                set(a, n + a, -s);
                set(n + a, a, s);
                set(n + a, n + a, c);
            }
            "Sgate" => {
                let (r, phi) = (a[0], a[1]);
                assert!(phi == 0.0 || phi == std::f64::consts::PI);
                let r = if phi == 0.0 { r } else { -r };
                let a = f.modes[0];
                set(a, a, (-r).exp());
                set(n + a, n + a, r.exp());
            }
            "BSgate" => {
                let (theta, phi) = (a[0], a[1]);
                assert_eq!(phi, 0.0);
                let (s, c) = theta.sin_cos();
                let [a, b] = f.modes;
                for off in [0, n] {
                    set(off + a, off + a, c);
                    set(off + a, off + b, -s);
                    set(off + b, off + a, s);
                    set(off + b, off + b, c);
                }
            }
            "Passive2" => {
                let w = passive::w_from_args(a);
                let [a, b] = f.modes;
                let idx = [a, b];
                for (ii, &i) in idx.iter().enumerate() {
                    for (jj, &j) in idx.iter().enumerate() {
                        let z = w[ii][jj];
                        set(i, j, z.re);
                        set(i, n + j, -z.im);
                        set(n + i, j, z.im);
                        set(n + i, n + j, z.re);
                    }
                }
            }
            other => panic!("unexpected factor {other}"),
        }
        m
    }

    /// A random symplectic on n modes: passive(U_a) squeeze passive(U_b) with seeded angles.
    fn random_symplectic(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64)
        };
        let d = 2 * n;
        let mut s = identity(d);
        for layer in 0..3 {
            let mut fs = Vec::new();
            for a in 0..n {
                fs.push(Factor {
                    gate: Gate::new(&rgate::RGATE, &[6.0 * rnd()]),
                    modes: [a, 0],
                });
                if layer == 1 {
                    fs.push(Factor {
                        gate: Gate::new(&sgate::SGATE, &[1.2 * rnd() - 0.6, 0.0]),
                        modes: [a, 0],
                    });
                }
            }
            for a in 0..n.saturating_sub(1) {
                fs.push(Factor {
                    gate: Gate::new(&bsgate::BSGATE, &[3.0 * rnd(), 0.0]),
                    modes: [a, a + 1],
                });
            }
            for f in &fs {
                s = matmul(d, &factor_symplectic(n, f), &s);
            }
        }
        s
    }

    fn product(n: usize, fs: &[Factor]) -> Vec<f64> {
        let d = 2 * n;
        fs.iter().fold(identity(d), |acc, f| {
            matmul(d, &factor_symplectic(n, f), &acc)
        })
    }

    fn as_c(s: &[f64]) -> Vec<C> {
        s.iter().map(|&x| C::new(x, 0.0)).collect()
    }

    #[test]
    fn decomposition_reconstructs_random_symplectic() {
        for n in 1..=4 {
            for seed in 0..5 {
                let s = random_symplectic(n, 17 * seed + n as u64);
                assert!(symplectic_error(n, &s) < 1e-12);
                let bm = bloch_messiah(n, &s, 1e-10).unwrap();
                let d = 2 * n;
                assert!(symplectic_error(n, &bm.o1) < 1e-10);
                assert!(symplectic_error(n, &bm.o2) < 1e-10);
                let fs = decompose(&as_c(&s), n, false, 1e-10).unwrap();
                let p = product(n, &fs);
                let e = frob_diff(&p, &s);
                assert!(e < 1e-10, "n {n} seed {seed}: |prod - S| = {e}");
                for w in bm.s.windows(2) {
                    assert!(w[0] >= w[1] && w[1] >= 1.0 - 1e-12);
                }
                let _ = d;
            }
        }
    }

    /// Equal squeezers (a degenerate group) and unsqueezed modes (s = 1, several of them).
    #[test]
    fn decomposition_reconstructs_degenerate_squeezing() {
        let n = 3;
        let f = |gate, modes| Factor { gate, modes };
        let cases = [
            vec![
                f(Gate::new(&rgate::RGATE, &[0.5]), [1, 0]),
                f(Gate::new(&sgate::SGATE, &[0.3, 0.0]), [0, 0]),
                f(Gate::new(&sgate::SGATE, &[0.3, 0.0]), [1, 0]),
                f(Gate::new(&sgate::SGATE, &[0.3, 0.0]), [2, 0]),
                f(Gate::new(&bsgate::BSGATE, &[0.7, 0.0]), [0, 1]),
                f(Gate::new(&rgate::RGATE, &[-1.2]), [2, 0]),
                f(Gate::new(&bsgate::BSGATE, &[0.4, 0.0]), [1, 2]),
            ],
            vec![
                f(Gate::new(&rgate::RGATE, &[0.9]), [0, 0]),
                f(Gate::new(&bsgate::BSGATE, &[0.3, 0.0]), [0, 1]),
                f(Gate::new(&sgate::SGATE, &[-0.5, 0.0]), [2, 0]),
                f(Gate::new(&bsgate::BSGATE, &[1.1, 0.0]), [1, 2]),
                f(Gate::new(&rgate::RGATE, &[2.0]), [1, 0]),
                f(Gate::new(&bsgate::BSGATE, &[-0.6, 0.0]), [0, 1]),
            ],
        ];
        for (k, fs) in cases.iter().enumerate() {
            let s = product(n, fs);
            let out = decompose(&as_c(&s), n, false, 1e-10).unwrap();
            let e = frob_diff(&product(n, &out), &s);
            assert!(e < 1e-10, "case {k}: |prod - S| = {e}");
            let squeezers = out.iter().filter(|f| f.gate.name() == "Sgate").count();
            assert_eq!(squeezers, if k == 0 { 3 } else { 1 }, "case {k}");
        }
    }

    #[test]
    fn passive_symplectic_has_no_squeezers() {
        let n = 3;
        let mut s = identity(2 * n);
        for (k, f) in [
            Factor {
                gate: Gate::new(&bsgate::BSGATE, &[0.7, 0.0]),
                modes: [0, 1],
            },
            Factor {
                gate: Gate::new(&rgate::RGATE, &[1.1]),
                modes: [2, 0],
            },
            Factor {
                gate: Gate::new(&bsgate::BSGATE, &[-0.4, 0.0]),
                modes: [1, 2],
            },
        ]
        .iter()
        .enumerate()
        {
            let _ = k;
            s = matmul(2 * n, &factor_symplectic(n, f), &s);
        }
        let fs = decompose(&as_c(&s), n, false, 1e-10).unwrap();
        assert!(fs.iter().all(|f| f.gate.name() != "Sgate"));
        assert!(frob_diff(&product(n, &fs), &s) < 1e-10);
        assert!(decompose(&as_c(&s), n, true, 1e-10).unwrap().is_empty());
    }

    #[test]
    fn rejects_non_symplectic_and_bad_shape() {
        let mut s = identity(4);
        s[0] = 2.0;
        let e = decompose(&as_c(&s), 2, false, 1e-10)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("GaussianTransform") && e.contains("not symplectic"),
            "{e}"
        );
        // A reflection is orthogonal but not symplectic.
        let mut r = identity(4);
        r[0] = -1.0;
        let e = decompose(&as_c(&r), 2, false, 1e-10)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not symplectic"), "{e}");
        assert!(decompose(&as_c(&identity(4)), 3, false, 1e-10).is_err());
        let mut c = as_c(&identity(4));
        c[1] = C::new(0.0, 1.0);
        assert!(decompose(&c, 2, false, 1e-10).is_err());
    }
}
