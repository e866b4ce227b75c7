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
}
