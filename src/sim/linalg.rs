//! Small dense linear algebra the gates need: a real symmetric eigensolver (cyclic Jacobi),
//! used once per cutoff to diagonalise the truncated x^3 of Vgate and by the Bloch-Messiah
//! decomposition of GaussianTransform, plus real row-major matrix helpers for the latter.

/// Row-major `n x n` real product `a b`.
pub fn matmul(n: usize, a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            let x = a[i * n + k];
            if x == 0.0 {
                continue;
            }
            for j in 0..n {
                out[i * n + j] += x * b[k * n + j];
            }
        }
    }
    out
}

/// Row-major transpose of an `n x n` matrix.
pub fn transpose(n: usize, a: &[f64]) -> Vec<f64> {
    (0..n * n).map(|k| a[(k % n) * n + k / n]).collect()
}

/// `f(a) = V diag(f(vals)) V^T` of a real symmetric `a` (e.g. `f = sqrt` for the polar factor,
/// `f = 1/sqrt` for the inverse square root).
pub fn sym_fn(n: usize, a: &[f64], f: impl Fn(f64) -> f64) -> Vec<f64> {
    let (vals, v) = sym_eigen(n, a);
    let fv: Vec<f64> = vals.iter().map(|&x| f(x)).collect();
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = (0..n).map(|k| v[i * n + k] * fv[k] * v[j * n + k]).sum();
        }
    }
    out
}

/// Eigen-decomposition of the real symmetric `n x n` row-major matrix `a`:
/// returns (eigenvalues, V) with V row-major and column k the k-th eigenvector, so that
/// `a = V diag(vals) V^T`. Cyclic Jacobi rotations until the off-diagonal is below 1e-15 of
/// the norm (accurate to rounding, fine for n up to a few hundred).
pub fn sym_eigen(n: usize, a: &[f64]) -> (Vec<f64>, Vec<f64>) {
    assert_eq!(a.len(), n * n);
    let mut m = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let norm: f64 = m.iter().map(|x| x * x).sum::<f64>().sqrt();
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i * n + j] * m[i * n + j])
            .sum::<f64>()
            .sqrt();
        if off <= 1e-15 * norm.max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                let apq = m[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let app = m[p * n + p];
                let aqq = m[q * n + q];
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A <- J^T A J with J the (p, q) rotation.
                for k in 0..n {
                    let akp = m[k * n + p];
                    let akq = m[k * n + q];
                    m[k * n + p] = c * akp - s * akq;
                    m[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let apk = m[p * n + k];
                    let aqk = m[q * n + k];
                    m[p * n + k] = c * apk - s * aqk;
                    m[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let vals = (0..n).map(|i| m[i * n + i]).collect();
    (vals, v)
}

/// Eigenvalues of the real symmetric tridiagonal matrix with diagonal `diag` (length `n`) and
/// off-diagonal `off` (`off[i]` couples `i` and `i + 1`, length `n - 1`), and the first `rows`
/// rows of its eigenvector matrix (`vecs[r * n + k]`: component `r` of eigenvector `k`), by
/// the implicit QL method with Wilkinson shifts: each plane rotation updates only the kept
/// rows, so the cost is `O(n^2 rows)` rather than the `O(n^3)` of [`sym_eigen`]. Panics
/// after 60 iterations on one eigenvalue (never seen: QL converges cubically).
pub fn tridiag_eigen(diag: &[f64], off: &[f64], rows: usize) -> (Vec<f64>, Vec<f64>) {
    let n = diag.len();
    assert!(rows <= n && (n == 0 || off.len() == n - 1));
    let mut d = diag.to_vec();
    let mut e = off.to_vec();
    e.push(0.0);
    let mut z = vec![0.0; rows * n];
    for r in 0..rows {
        z[r * n + r] = 1.0;
    }
    for l in 0..n {
        let mut iter = 0;
        loop {
            // The first negligible off-diagonal element at or after l splits the matrix.
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iter += 1;
            assert!(iter <= 60, "tridiag_eigen: no convergence");
            // Wilkinson shift from the leading 2x2 block, then rotations from m up to l.
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut deflated = false;
            for i in (l..m).rev() {
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    deflated = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                for row in 0..rows {
                    let zi = z[row * n + i];
                    let zi1 = z[row * n + i + 1];
                    z[row * n + i + 1] = s * zi + c * zi1;
                    z[row * n + i] = c * zi - s * zi1;
                }
            }
            if deflated {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    (d, z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sym_fn_sqrt_squares_back() {
        let n = 4;
        // a = b b^T + I is symmetric positive definite.
        let b: Vec<f64> = (0..n * n)
            .map(|k| ((k * 7 + 3) % 11) as f64 / 5.0 - 1.0)
            .collect();
        let mut a = matmul(n, &b, &transpose(n, &b));
        for i in 0..n {
            a[i * n + i] += 1.0;
        }
        let r = sym_fn(n, &a, f64::sqrt);
        let rr = matmul(n, &r, &r);
        for k in 0..n * n {
            assert!((rr[k] - a[k]).abs() < 1e-12, "{k}: {} vs {}", rr[k], a[k]);
        }
        let ri = sym_fn(n, &a, |x| 1.0 / x.sqrt());
        let id = matmul(n, &r, &ri);
        for (k, x) in id.iter().enumerate() {
            let want = if k / n == k % n { 1.0 } else { 0.0 };
            assert!((x - want).abs() < 1e-12);
        }
    }

    #[test]
    fn reconstructs_symmetric_matrix() {
        let n = 6;
        let a: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                ((i + 1) * (j + 1)) as f64 / (1.0 + (i as f64 - j as f64).abs())
                    + (i == j) as u8 as f64
            })
            .collect();
        let (vals, v) = sym_eigen(n, &a);
        for i in 0..n {
            for j in 0..n {
                let r: f64 = (0..n).map(|k| v[i * n + k] * vals[k] * v[j * n + k]).sum();
                assert!((r - a[i * n + j]).abs() < 1e-12, "{i} {j} {r}");
            }
        }
    }

    #[test]
    fn tridiagonal_ql_agrees_with_jacobi() {
        let n = 30;
        let diag: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let off: Vec<f64> = (1..n).map(|i| (i as f64).sqrt()).collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = diag[i];
            if i + 1 < n {
                a[i * n + i + 1] = off[i];
                a[(i + 1) * n + i] = off[i];
            }
        }
        let rows = 5;
        let (vals, vecs) = tridiag_eigen(&diag, &off, rows);
        let (jv, jvecs) = sym_eigen(n, &a);
        // Each QL pair (value, first rows of its vector) matches the Jacobi pair of the same
        // value, up to the vector's sign.
        for k in 0..n {
            let j = (0..n)
                .min_by(|&x, &y| (jv[x] - vals[k]).abs().total_cmp(&(jv[y] - vals[k]).abs()))
                .unwrap();
            assert!((jv[j] - vals[k]).abs() < 1e-12, "eigenvalue {k}");
            let dot: f64 = (0..rows).map(|r| vecs[r * n + k] * jvecs[r * n + j]).sum();
            let sign = if dot < 0.0 { -1.0 } else { 1.0 };
            for r in 0..rows {
                assert!((vecs[r * n + k] - sign * jvecs[r * n + j]).abs() < 1e-10);
            }
        }
    }
}
