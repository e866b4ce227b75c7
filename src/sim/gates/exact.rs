//! Exact matrix elements of the gates Strawberry Fields builds from truncated factors: any
//! Gaussian unitary without displacement on `k` modes (CXgate, CZgate, Pgate, passive
//! interferometers) by its Fock-space generating function, and the cubic phase gate by
//! Gauss-Hermite quadrature of its position-space integral. Each element is that of the
//! infinite-dimensional operator; the truncation to the cutoff happens once, at the end.
//!
//! Gaussian unitaries (hbar = 2, `a = (x + i p)/2`): with the Heisenberg map
//! `U^+ a U = A a + B a^+` (`A`, `B` k x k), the unnormalised coherent-state matrix element
//! is `(alpha|U|beta) = <0|U|0> exp(½ alpha*^T X alpha* + alpha*^T M beta + ½ beta^T Z beta)`
//! with `M = (conj A)^{-T}`, `Z = -(conj A)^{-1} conj B`, `X = B (conj A)^{-1}`, and
//! `<0|U|0> = det(conj A)^{-1/2}` (from `a U|beta) = U (A beta + B d/dbeta)|beta)` and the
//! same for `a^+`; the square root's branch is the one continuous from the identity, the
//! principal one wherever `Re det(conj A) > 0`, which holds for every gate here). The
//! elements `<m|U|n>` are the Taylor coefficients of that Gaussian, so they follow from the
//! recurrence of `sim::gates` (`sqrt(k_i + 1) G[k + e_i] = sum_j R_ij sqrt(k_j) G[k - e_j]`,
//! `R = [[X, M], [M^T, Z]]`), every term lowering an index: exact at any cutoff.
//!
//! Vgate(gamma) = `exp(i gamma x^3 / 6)`: `<m|V|n> = ∫ psi_m psi_n e^{i gamma x^3/6} dx`,
//! evaluated by `L`-point Gauss-Hermite quadrature, i.e. `V_L diag(e^{i gamma l^3/6}) V_L^T`
//! with `l`, `V_L` the eigenpairs of the truncated `x = a + a^+` at `L` (its eigenvalues are
//! the quadrature nodes and `V_L[n, k] = psi_n(l_k) sqrt(w_k)`). The rule is exact for
//! polynomial times Gaussian integrands of degree below `2L`; for the cubic phase it
//! converges as `L` grows (`L = c + 400` here: within 3e-13 of the exponential at cutoff 400
//! for |gamma| <= 0.8 at cutoffs up to 10, `tests/exact_ops.rs`; the rule is built once per
//! cutoff and thread). SF's reading is `expm(i gamma (x_c)^3 / 6)` of the truncated `x`
//! cubed at the cutoff itself.

use super::{sq, I, ZERO};
use crate::sim::linalg::tridiag_eigen;
use num_complex::Complex64 as C;

/// Inverse of the `k x k` row-major complex matrix `a` (Gauss-Jordan, partial pivoting).
fn inverse(k: usize, a: &[C]) -> Vec<C> {
    let mut m = a.to_vec();
    let mut inv = vec![ZERO; k * k];
    for i in 0..k {
        inv[i * k + i] = C::new(1.0, 0.0);
    }
    for col in 0..k {
        let piv = (col..k)
            .max_by(|&x, &y| m[x * k + col].norm().total_cmp(&m[y * k + col].norm()))
            .unwrap_or(col);
        for j in 0..k {
            m.swap(col * k + j, piv * k + j);
            inv.swap(col * k + j, piv * k + j);
        }
        let p = m[col * k + col];
        for j in 0..k {
            m[col * k + j] /= p;
            inv[col * k + j] /= p;
        }
        for r in 0..k {
            if r != col {
                let f = m[r * k + col];
                if f != ZERO {
                    for j in 0..k {
                        let (mc, ic) = (m[col * k + j], inv[col * k + j]);
                        m[r * k + j] -= f * mc;
                        inv[r * k + j] -= f * ic;
                    }
                }
            }
        }
    }
    inv
}

fn det(k: usize, a: &[C]) -> C {
    let mut m = a.to_vec();
    let mut d = C::new(1.0, 0.0);
    for col in 0..k {
        let piv = (col..k)
            .max_by(|&x, &y| m[x * k + col].norm().total_cmp(&m[y * k + col].norm()))
            .unwrap_or(col);
        if piv != col {
            for j in 0..k {
                m.swap(col * k + j, piv * k + j);
            }
            d = -d;
        }
        let p = m[col * k + col];
        d *= p;
        if p == ZERO {
            return ZERO;
        }
        for r in col + 1..k {
            let f = m[r * k + col] / p;
            for j in col..k {
                let mc = m[col * k + j];
                m[r * k + j] -= f * mc;
            }
        }
    }
    d
}

/// The Fock matrix of the Gaussian unitary with Heisenberg map `U^+ a U = A a + B a^+` on `k`
/// modes at `cutoff`: `out[m * c^k + n] = <m|U|n>`, `m`, `n` the modes' photon numbers as
/// base-`c` digits (mode 0 most significant). `passive`: `B = 0` and `U|0> = |0>` (SF's
/// passive gates), so `<0|U|0> = 1` without `det`'s phase.
pub fn gaussian_unitary(a: &[C], b: &[C], k: usize, cutoff: usize, passive: bool, out: &mut [C]) {
    let c = cutoff;
    let d = c.pow(k as u32);
    assert_eq!(out.len(), d * d);
    assert!(a.len() == k * k && b.len() == k * k);
    let ac: Vec<C> = a.iter().map(|z| z.conj()).collect();
    let bc: Vec<C> = b.iter().map(|z| z.conj()).collect();
    let aci = inverse(k, &ac);
    let mul = |x: &[C], y: &[C]| -> Vec<C> {
        let mut r = vec![ZERO; k * k];
        for i in 0..k {
            for l in 0..k {
                for j in 0..k {
                    r[i * k + j] += x[i * k + l] * y[l * k + j];
                }
            }
        }
        r
    };
    let x = mul(b, &aci);
    let z: Vec<C> = mul(&aci, &bc).into_iter().map(|v| -v).collect();
    // M[i][j] = aci[j][i].
    let n2 = 2 * k;
    let mut r = vec![ZERO; n2 * n2];
    for i in 0..k {
        for j in 0..k {
            r[i * n2 + j] = x[i * k + j];
            r[i * n2 + k + j] = aci[j * k + i];
            r[(k + i) * n2 + j] = aci[i * k + j];
            r[(k + i) * n2 + k + j] = z[i * k + j];
        }
    }
    let c0 = if passive {
        C::new(1.0, 0.0)
    } else {
        det(k, &ac).sqrt().inv()
    };
    // The 2k-digit index (m_0..m_{k-1}, n_0..n_{k-1}) in base c is the flat `m * d + n`.
    let total = d * d;
    let stride: Vec<usize> = (0..n2).map(|i| c.pow((n2 - 1 - i) as u32)).collect();
    let mut digits = vec![0usize; n2];
    out[0] = c0;
    for flat in 1..total {
        // Increment the digits to `flat`.
        let mut i = n2 - 1;
        loop {
            digits[i] += 1;
            if digits[i] < c {
                break;
            }
            digits[i] = 0;
            i -= 1;
        }
        // Lower the first nonzero digit: G[q + e_i] = sum_j R_ij sqrt(q_j) G[q - e_j] / sqrt(q_i + 1).
        let lead = digits.iter().position(|&v| v > 0).unwrap_or(0);
        let base = flat - stride[lead];
        let qi = digits[lead] - 1;
        let mut acc = ZERO;
        for j in 0..n2 {
            let qj = if j == lead { qi } else { digits[j] };
            let rij = r[lead * n2 + j];
            if qj > 0 && rij != ZERO {
                acc += rij * sq(qj) * out[base - stride[j]];
            }
        }
        out[flat] = acc / sq(qi + 1);
    }
}

/// Heisenberg map `(A, B)` of CXgate(s) = `exp(-i s x_0 p_1 / 2)`: `x_1 -> x_1 + s x_0`,
/// `p_0 -> p_0 - s p_1`, i.e. `a_0 -> a_0 - s/2 (a_1 - a_1^+)`, `a_1 -> a_1 + s/2 (a_0 + a_0^+)`.
pub fn cx_map(s: f64) -> ([C; 4], [C; 4]) {
    let h = C::new(0.5 * s, 0.0);
    let one = C::new(1.0, 0.0);
    ([one, -h, h, one], [ZERO, h, h, ZERO])
}

/// Heisenberg map of CZgate(s) = `exp(i s x_0 x_1 / 2)`: `p_0 -> p_0 + s x_1`,
/// `p_1 -> p_1 + s x_0`, i.e. `a_j -> a_j + i s/2 (a_k + a_k^+)`.
pub fn cz_map(s: f64) -> ([C; 4], [C; 4]) {
    let h = I * (0.5 * s);
    let one = C::new(1.0, 0.0);
    ([one, h, h, one], [ZERO, h, h, ZERO])
}

/// CXgate(s) (`cz` false) or CZgate(s) (`cz` true) into `u` (`c^2 x c^2`, mode 0 the most
/// significant digit) and, with `d`, `dU/ds` into it. Both are `U = exp(s G)` with
/// `G = -(i/2) x_0 p_1` (CX) or `G = (i/2) x_0 x_1` (CZ), so `dU/ds = G U` in the
/// untruncated space; `G` moves each photon number by one, so rows `< c` of `G U` need `U`'s
/// rows up to `c`: its exact elements at cutoff `c + 1`, into `big` (`(c + 1)^4`). In the
/// Fock basis `x = a + a^+` (`<m|x|m+1> = <m+1|x|m> = sqrt(m+1)`) and `p = -i (a - a^+)`
/// (`<m|p|m+1> = -i sqrt(m+1)`, `<m+1|p|m> = i sqrt(m+1)`).
pub fn two_mode_d_matrix(
    cz: bool,
    s: f64,
    c: usize,
    u: &mut [C],
    d: Option<&mut [C]>,
    big: &mut Vec<C>,
) {
    let (a, b) = if cz { cz_map(s) } else { cx_map(s) };
    let Some(d) = d else {
        gaussian_unitary(&a, &b, 2, c, false, u);
        return;
    };
    let cb = c + 1;
    let db = cb * cb;
    big.clear();
    big.resize(db * db, ZERO);
    gaussian_unitary(&a, &b, 2, cb, false, big);
    // <m|x|k> and <m|p|k> for |m - k| = 1 (zero otherwise).
    let x = |m: usize, k: usize| if k == m + 1 { sq(k) } else { sq(m) };
    let p = |m: usize, k: usize| {
        if k == m + 1 {
            C::new(0.0, -sq(k))
        } else {
            C::new(0.0, sq(m))
        }
    };
    // The prefactor of G: -(i/2) (CX) or (i/2) (CZ).
    let pre = C::new(0.0, if cz { 0.5 } else { -0.5 });
    let dc = c * c;
    for m0 in 0..c {
        for m1 in 0..c {
            let row = m0 * c + m1;
            for (mm, uu) in u[row * dc..(row + 1) * dc].iter_mut().enumerate() {
                *uu = big[(m0 * cb + m1) * db + (mm / c) * cb + mm % c];
            }
            let dr = &mut d[row * dc..(row + 1) * dc];
            dr.fill(ZERO);
            for k0 in [m0.wrapping_sub(1), m0 + 1] {
                if k0 > c {
                    continue; // m0 = 0 has no k0 = m0 - 1
                }
                for k1 in [m1.wrapping_sub(1), m1 + 1] {
                    if k1 > c {
                        continue;
                    }
                    let g = pre
                        * x(m0, k0)
                        * if cz {
                            C::new(x(m1, k1), 0.0)
                        } else {
                            p(m1, k1)
                        };
                    let from = (k0 * cb + k1) * db;
                    for (n, dv) in dr.iter_mut().enumerate() {
                        *dv += g * big[from + (n / c) * cb + n % c];
                    }
                }
            }
        }
    }
}

/// Heisenberg map of Pgate(s) = `exp(i s x^2 / 4)`: `p -> p + s x`,
/// `a -> (1 + i s/2) a + i s/2 a^+`.
pub fn p_map(s: f64) -> (C, C) {
    (C::new(1.0, 0.5 * s), C::new(0.0, 0.5 * s))
}

/// Row-major `c x c` matrix of Pgate(s) (the exact elements, global phase included:
/// `<0|P|0> = (1 - i s/2)^{-1/2}`).
pub fn pgate_matrix(s: f64, c: usize, out: &mut [C]) {
    let (a, b) = p_map(s);
    gaussian_unitary(&[a], &[b], 1, c, false, out);
}

/// Pgate(s) into `u` and `dU/ds` into `d`: `dU/ds = (i/4) x^2 U` in the untruncated space,
/// exact from `U` at cutoff `c + 2` (`x^2` reaches two places off the diagonal); `big` is
/// scratch of `(c + 2)^2`.
pub fn pgate_d_matrix(s: f64, c: usize, u: &mut [C], d: &mut [C], big: &mut [C]) {
    let cb = c + 2;
    pgate_matrix(s, cb, big);
    for m in 0..c {
        for n in 0..c {
            u[m * c + n] = big[m * cb + n];
            // (x^2)[m, m] = 2m + 1, (x^2)[m, m +- 2] = sqrt((m+1)(m+2)) resp. sqrt(m(m-1)).
            let mut acc = (2 * m + 1) as f64 * big[m * cb + n];
            acc += sq(m + 1) * sq(m + 2) * big[(m + 2) * cb + n];
            if m >= 2 {
                acc += sq(m) * sq(m - 1) * big[(m - 2) * cb + n];
            }
            d[m * c + n] = I * 0.25 * acc;
        }
    }
}

/// The `L`-point Gauss-Hermite rule of Vgate's integrals for cutoff `c`: the eigenpairs of
/// the truncated `x = a + a^+` at `L = c + 400`, rows `n < c` of the eigenvectors kept.
#[derive(Clone, Debug)]
pub struct VgateQuadrature {
    pub cutoff: usize,
    nodes: Vec<f64>,
    /// `vecs[n * L + k] = psi_n(l_k) sqrt(w_k)`, `n < cutoff`.
    vecs: Vec<f64>,
}

impl VgateQuadrature {
    pub fn new(cutoff: usize) -> Self {
        Self::with_nodes(cutoff, cutoff + 400)
    }

    pub fn with_nodes(cutoff: usize, l: usize) -> Self {
        // x = a + a^+ is tridiagonal: zero diagonal, sqrt(n) beside it.
        let off: Vec<f64> = (1..l).map(sq).collect();
        let (nodes, vecs) = tridiag_eigen(&vec![0.0; l], &off, cutoff.min(l));
        VgateQuadrature {
            cutoff,
            nodes,
            vecs,
        }
    }

    fn spectral(&self, f: impl Fn(f64) -> C, out: &mut [C]) {
        let (c, l) = (self.cutoff, self.nodes.len());
        assert_eq!(out.len(), c * c);
        out.fill(ZERO);
        for k in 0..l {
            let w = f(self.nodes[k]);
            for i in 0..c {
                let vik = w * self.vecs[i * l + k];
                for j in 0..c {
                    out[i * c + j] += vik * self.vecs[j * l + k];
                }
            }
        }
    }

    /// Row-major matrix of Vgate(gamma).
    pub fn matrix(&self, gamma: f64, out: &mut [C]) {
        self.spectral(|x| C::from_polar(1.0, gamma * x * x * x / 6.0), out);
    }

    /// `dU/dgamma = (i x^3 / 6) U`, by the same rule.
    pub fn d_matrix(&self, gamma: f64, out: &mut [C]) {
        self.spectral(
            |x| {
                let x3 = x * x * x / 6.0;
                C::new(0.0, x3) * C::from_polar(1.0, gamma * x3)
            },
            out,
        );
    }
}
