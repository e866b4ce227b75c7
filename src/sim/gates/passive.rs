//! Any passive (number-conserving) two-mode linear-optics gate from its 2x2 unitary `W`:
//! the shared engine of BSgate, MZgate and two-mode Interferometer.
//!
//! Convention: `U a_j^+ U^+ = sum_i W[i][j] a_i^+`, so `<m,n|U|p,q>` has generating function
//! `exp(alpha^T W beta)` (alpha: output, beta: input). Recurrences (all in n0+n1 sectors):
//!   `sqrt(q) Z[m,n,p,q] = W01 sqrt(m) Z[m-1,n,p,q-1] + W11 sqrt(n) Z[m,n-1,p,q-1]   (q > 0)`
//!   `sqrt(p) Z[m,n,p,0] = W00 sqrt(m) Z[m-1,n,p-1,0] + W10 sqrt(n) Z[m,n-1,p-1,0]`
//! with `Z[0,0,0,0] = 1`. Derivatives are the forward-mode derivatives of these recurrences for
//! given dW (exact: every element is a polynomial in the entries of W).

use super::def::{Ctx, Form, GateDef};
use super::{isq, sq, SectorKind, SectorTable, ZERO};
use num_complex::Complex64 as C;

/// A 2x2 complex matrix, `w[row][col]`.
pub type W2 = [[C; 2]; 2];

/// Sector data of the passive gate with mode matrix `w` into `out` (length `table.total`).
pub fn matrix(w: &W2, table: &SectorTable, out: &mut [C]) {
    build(w, &[], table, out, &mut []);
}

/// `out` as [`matrix`], and `douts[k]` = d out / d t_k for the directions `dws[k]` = dW/dt_k.
pub fn matrix_with_grad(
    w: &W2,
    dws: &[W2],
    table: &SectorTable,
    out: &mut [C],
    douts: &mut [&mut [C]],
) {
    build(w, dws, table, out, douts);
}

fn build(w: &W2, dws: &[W2], t: &SectorTable, out: &mut [C], douts: &mut [&mut [C]]) {
    assert_eq!(t.kind, SectorKind::Sum, "passive gates use n0+n1 sectors");
    assert_eq!(out.len(), t.total);
    assert_eq!(dws.len(), douts.len());
    for d in douts.iter() {
        assert_eq!(d.len(), t.total);
    }
    if t.total == 0 {
        return;
    }
    out[0] = C::new(1.0, 0.0);
    for d in douts.iter_mut() {
        d[0] = ZERO;
    }
    for s in 1..t.sectors.len() {
        let sec = t.sectors[s];
        let prev = t.sectors[s - 1];
        for j in 0..sec.len {
            let (p, q) = sec.state(j);
            // Column in the previous sector and the coefficient pair of the recurrence used.
            let (col_n0, ca, cb, den, sel) = if q > 0 {
                (p, w[0][1], w[1][1], q, 1usize)
            } else {
                (p - 1, w[0][0], w[1][0], p, 0usize)
            };
            let pj = col_n0 - prev.n0_lo;
            let inv = isq(den);
            for i in 0..sec.len {
                let (m, n) = sec.state(i);
                let idx = sec.start + i * sec.len + j;
                let ia = if m >= 1 {
                    Some(prev.start + (m - 1 - prev.n0_lo) * prev.len + pj)
                } else {
                    None
                };
                let ib = if n >= 1 {
                    Some(prev.start + (m - prev.n0_lo) * prev.len + pj)
                } else {
                    None
                };
                let fa = sq(m) * inv;
                let fb = sq(n) * inv;
                let za = ia.map_or(ZERO, |k| out[k]);
                let zb = ib.map_or(ZERO, |k| out[k]);
                out[idx] = ca * fa * za + cb * fb * zb;
                for (dw, d) in dws.iter().zip(douts.iter_mut()) {
                    let (dca, dcb) = if sel == 1 {
                        (dw[0][1], dw[1][1])
                    } else {
                        (dw[0][0], dw[1][0])
                    };
                    let dza = ia.map_or(ZERO, |k| d[k]);
                    let dzb = ib.map_or(ZERO, |k| d[k]);
                    d[idx] = (dca * za + ca * dza) * fa + (dcb * zb + cb * dzb) * fb;
                }
            }
        }
    }
}

/// The recurrences' start, shared by [`matrix_real`] and [`matrix_real_with_grad`]: the
/// sector checks, `out[0] = 1` and the square-root tables (`None` for an empty table).
fn real_start(t: &SectorTable, out: &mut [C]) -> Option<super::SqrtTables> {
    assert_eq!(t.kind, SectorKind::Sum, "passive gates use n0+n1 sectors");
    assert_eq!(out.len(), t.total);
    if t.total == 0 {
        return None;
    }
    out[0] = C::new(1.0, 0.0);
    Some(super::SqrtTables::new(2 * t.cutoff))
}

/// Sector data of a passive gate with a *real* mode matrix `w` (e.g. BSgate at phi = 0), and
/// its derivative for the real direction `dw`: the recurrences of [`matrix`] in real
/// arithmetic, written into the real parts of `out` / `dout` (imaginary parts zeroed).
pub fn matrix_real_with_grad(
    w: &[[f64; 2]; 2],
    dw: &[[f64; 2]; 2],
    t: &SectorTable,
    out: &mut [C],
    dout: &mut [C],
) {
    let Some(tabs) = real_start(t, out) else {
        return;
    };
    let (sqt, isqt) = (tabs.sqrt(), tabs.inv_sqrt());
    assert_eq!(dout.len(), t.total);
    dout[0] = ZERO;
    for s in 1..t.sectors.len() {
        let sec = t.sectors[s];
        let prev = t.sectors[s - 1];
        let big_n = s; // n0 + n1 in this sector
        for j in 0..sec.len {
            let p = sec.n0_lo + j;
            let q = big_n - p;
            let (col_n0, ca, cb, dca, dcb, den) = if q > 0 {
                (p, w[0][1], w[1][1], dw[0][1], dw[1][1], q)
            } else {
                (p - 1, w[0][0], w[1][0], dw[0][0], dw[1][0], p)
            };
            let pj = col_n0 - prev.n0_lo;
            let inv = isqt[den];
            let (ca, cb, dca, dcb) = (ca * inv, cb * inv, dca * inv, dcb * inv);
            for i in 0..sec.len {
                let m = sec.n0_lo + i;
                let n = big_n - m;
                let idx = sec.start + i * sec.len + j;
                // rows (m-1, n) and (m, n-1) of the previous sector (absent at the edges)
                let za_k = (m >= 1).then(|| prev.start + (m - 1 - prev.n0_lo) * prev.len + pj);
                let zb_k = (n >= 1).then(|| prev.start + (m - prev.n0_lo) * prev.len + pj);
                let (za, zb) = (
                    za_k.map_or(0.0, |k| out[k].re),
                    zb_k.map_or(0.0, |k| out[k].re),
                );
                let (dza, dzb) = (
                    za_k.map_or(0.0, |k| dout[k].re),
                    zb_k.map_or(0.0, |k| dout[k].re),
                );
                let fa = sqt[m];
                let fb = sqt[n];
                out[idx] = C::new(ca * za * fa + cb * zb * fb, 0.0);
                dout[idx] = C::new((dca * za + ca * dza) * fa + (dcb * zb + cb * dzb) * fb, 0.0);
            }
        }
    }
}

/// [`matrix_real_with_grad`] without the derivative (what `bind_params` builds for every
/// beamsplitter): the same recurrence, the same products in the same order, in a loop of its
/// own without bounds checks.
pub fn matrix_real(w: &[[f64; 2]; 2], t: &SectorTable, out: &mut [C]) {
    let Some(tabs) = real_start(t, out) else {
        return;
    };
    let (sqt, isqt) = (tabs.sqrt(), tabs.inv_sqrt());
    for s in 1..t.sectors.len() {
        let sec = t.sectors[s];
        let prev = t.sectors[s - 1];
        let big_n = s; // n0 + n1 in this sector
        let (done, rest) = out.split_at_mut(sec.start);
        let prev_data = &done[prev.start..prev.start + prev.len * prev.len];
        let cur = &mut rest[..sec.len * sec.len];
        // Row i (state (m, n)) reads rows (m - 1, n) and (m, n - 1) of the previous sector,
        // its rows r0 + i - 1 and r0 + i; r0 = 1 once the sectors are cut by the cutoff.
        let r0 = sec.n0_lo - prev.n0_lo;
        for j in 0..sec.len {
            let p = sec.n0_lo + j;
            let q = big_n - p;
            let (col_n0, ca, cb, den) = if q > 0 {
                (p, w[0][1], w[1][1], q)
            } else {
                (p - 1, w[0][0], w[1][0], p)
            };
            let pj = col_n0 - prev.n0_lo;
            let inv = isqt[den];
            let (ca, cb) = (ca * inv, cb * inv);
            // Column pj of the previous sector, from its row r0 - 1 (absent when r0 = 0:
            // then the first row has m = 0 and no (m - 1, n)).
            let col = &prev_data[pj..];
            let mut za = if r0 >= 1 {
                col[(r0 - 1) * prev.len].re
            } else {
                0.0
            };
            // The last row has n = 0 (no (m, n - 1)) when the sector reaches m = N.
            let full = sec.n0_lo + sec.len - 1 < big_n;
            let rows = if full { sec.len } else { sec.len - 1 };
            let sq = &sqt[sec.n0_lo..sec.n0_lo + rows];
            let sqn = &sqt[big_n - sec.n0_lo + 1 - rows..=big_n - sec.n0_lo];
            // rows >= 1: a sector of one state (N, 0) is only N = 0, never built here.
            assert!(rows >= 1 && (r0 + rows - 1) * prev.len < col.len());
            assert!((rows - 1) * sec.len + j < cur.len());
            for i in 0..rows {
                // SAFETY: i < rows, and the row (r0 + i) of column pj and the entry (i, j) of
                // this sector lie in `col` and `cur` (asserted above for the last i).
                unsafe {
                    let zb = col.get_unchecked((r0 + i) * prev.len).re;
                    let v =
                        ca * za * sq.get_unchecked(i) + cb * zb * sqn.get_unchecked(rows - 1 - i);
                    *cur.get_unchecked_mut(i * sec.len + j) = C::new(v, 0.0);
                    // Row i + 1's (m' - 1, n') is this row's (m, n - 1).
                    za = zb;
                }
            }
            if !full {
                let i = sec.len - 1;
                cur[i * sec.len + j] =
                    C::new(ca * za * sqt[sec.n0_lo + i] + cb * 0.0 * sqt[0], 0.0);
            }
        }
    }
}

/// The mode matrix of a [`PASSIVE2`] from its eight arguments (re, im of W00, W01, W10, W11).
pub fn w_from_args(a: &[f64]) -> W2 {
    let z = |i: usize| C::new(a[2 * i], a[2 * i + 1]);
    [[z(0), z(1)], [z(2), z(3)]]
}

/// The eight arguments of a [`PASSIVE2`] with mode matrix `w`.
pub fn args_from_w(w: &W2) -> [f64; 8] {
    let mut a = [0.0; 8];
    for (i, z) in [w[0][0], w[0][1], w[1][0], w[1][1]].into_iter().enumerate() {
        a[2 * i] = z.re;
        a[2 * i + 1] = z.im;
    }
    a
}

/// A constant passive gate: its arguments are constants of a decomposition, so its
/// derivatives are zero.
fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    matrix(&w_from_args(a), x.sum, u);
    if let Some(d) = d {
        d.fill(ZERO);
    }
}

/// A constant passive two-mode gate from its 2x2 mode matrix (no row in the gate table: the
/// two-mode factors of an Interferometer or GaussianTransform).
pub const PASSIVE2: GateDef = GateDef::new("Passive2", Form::SectorSum, build_def);

#[cfg(test)]
mod tests {
    use super::*;

    /// The values-only recurrence gives the bits of the one that also carries a derivative,
    /// at cutoffs small and large (sectors cut by the cutoff or not), and equals the complex
    /// recurrence on the same real mode matrix.
    #[test]
    fn real_recurrence_without_derivative_matches_the_full_one() {
        for c in [1, 2, 3, 7, 16] {
            let t = SectorTable::new(SectorKind::Sum, c);
            let (s, co) = 0.37f64.sin_cos();
            let w = [[co, -s], [s, co]];
            let dw = [[-s, -co], [co, -s]];
            let (mut a, mut b, mut d) = (
                vec![ZERO; t.total],
                vec![ZERO; t.total],
                vec![ZERO; t.total],
            );
            matrix_real(&w, &t, &mut a);
            matrix_real_with_grad(&w, &dw, &t, &mut b, &mut d);
            let bits = |v: &[C]| {
                v.iter()
                    .map(|z| (z.re.to_bits(), z.im.to_bits()))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&a), bits(&b), "cutoff {c}");
            let wc = [
                [C::new(co, 0.0), C::new(-s, 0.0)],
                [C::new(s, 0.0), C::new(co, 0.0)],
            ];
            let mut z = vec![ZERO; t.total];
            matrix(&wc, &t, &mut z);
            for (x, y) in a.iter().zip(&z) {
                assert!((x - y).norm() < 1e-13, "cutoff {c}");
            }
        }
    }
}
