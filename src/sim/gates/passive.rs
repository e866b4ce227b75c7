//! Any passive (number-conserving) two-mode linear-optics gate from its 2x2 unitary `W`:
//! the shared engine of BSgate, MZgate and two-mode Interferometer.
//!
//! Convention: `U a_j^+ U^+ = sum_i W[i][j] a_i^+`, so `<m,n|U|p,q>` has generating function
//! `exp(alpha^T W beta)` (alpha: output, beta: input). Recurrences (all in n0+n1 sectors):
//!   sqrt(q) Z[m,n,p,q] = W01 sqrt(m) Z[m-1,n,p,q-1] + W11 sqrt(n) Z[m,n-1,p,q-1]   (q > 0)
//!   sqrt(p) Z[m,n,p,0] = W00 sqrt(m) Z[m-1,n,p-1,0] + W10 sqrt(n) Z[m,n-1,p-1,0]
//! with Z[0,0,0,0] = 1. Derivatives are the forward-mode derivatives of these recurrences for
//! given dW (exact: every element is a polynomial in the entries of W).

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

/// Sector data of a passive gate with a *real* mode matrix `w` (e.g. BSgate at phi = 0),
/// and optionally its derivative for the real direction `dw`: the same recurrences in real
/// arithmetic, written into the real parts of `out` / `dout` (imaginary parts zeroed).
pub fn matrix_real(
    w: &[[f64; 2]; 2],
    dw: Option<&[[f64; 2]; 2]>,
    t: &SectorTable,
    out: &mut [C],
    mut dout: Option<&mut [C]>,
) {
    assert_eq!(t.kind, SectorKind::Sum, "passive gates use n0+n1 sectors");
    assert_eq!(out.len(), t.total);
    if t.total == 0 {
        return;
    }
    let tabs = super::SqrtTables::new(2 * t.cutoff);
    let (sqt, isqt) = (tabs.sqrt(), tabs.inv_sqrt());
    out[0] = C::new(1.0, 0.0);
    if let Some(d) = dout.as_deref_mut() {
        assert_eq!(d.len(), t.total);
        d[0] = ZERO;
    }
    let zero = [[0.0; 2]; 2];
    let dw = dw.unwrap_or(&zero);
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
                let za_k = if m >= 1 {
                    Some(prev.start + (m - 1 - prev.n0_lo) * prev.len + pj)
                } else {
                    None
                };
                let zb_k = if n >= 1 {
                    Some(prev.start + (m - prev.n0_lo) * prev.len + pj)
                } else {
                    None
                };
                let za = za_k.map_or(0.0, |k| out[k].re);
                let zb = zb_k.map_or(0.0, |k| out[k].re);
                let fa = sqt[m];
                let fb = sqt[n];
                out[idx] = C::new(ca * za * fa + cb * zb * fb, 0.0);
                if let Some(d) = dout.as_deref_mut() {
                    let dza = za_k.map_or(0.0, |k| d[k].re);
                    let dzb = zb_k.map_or(0.0, |k| d[k].re);
                    d[idx] = C::new((dca * za + ca * dza) * fa + (dcb * zb + cb * dzb) * fb, 0.0);
                }
            }
        }
    }
}
