//! Group weights: the dot products of row pairs of the kept states and cotangents over every
//! other index that the closed-form derivatives read (see `exec::closed`), on one axis
//! ([`Group::Diag`], [`Group::Col`]) or on a sector kernel's two axes ([`Group::Shift2`],
//! [`Group::SectorEdges`]).

use super::layout::{Geometry, SectorOffsets, SectorTable};
use crate::sim::simd::{
    as_f64, as_f64_mut, axpy_conj, conj_mul_acc, conj_mul_add, conj_mul_add2_avx2, dispatch,
    row_dot,
};
use num_complex::Complex64 as C;

/// A group of `c` row pairs of one axis whose dot products over every other index a
/// closed-form derivative needs (see `exec::closed`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// Pairs `(k, k + d)`, `k < c` (0 where `k + d` is out of range): a diagonal of `W`.
    Diag(isize),
    /// Pairs `(m, n)`, `m < c`: a column of `W`.
    Col(usize),
    /// Two axes `(a, b)` of a sector kernel: pairs `((k0, k1), (k0 + d0, k1 + d1))`, entry
    /// `k0 c + k1` (`c^2` entries).
    Shift2(isize, isize),
    /// Two axes of an `n_a + n_b` sector kernel: for each sector `N = c ..= 2c - 2`, each row
    /// `m` of its block paired with the block's first and with its last element (two entries
    /// per row, `c (c - 1)` in all).
    SectorEdges,
}

impl Group {
    /// Number of pairs (entries) at cutoff `c`.
    pub fn len(&self, c: usize) -> usize {
        match self {
            Group::Diag(_) | Group::Col(_) => c,
            Group::Shift2(..) => c * c,
            Group::SectorEdges => c * c.saturating_sub(1),
        }
    }
}

/// The two axes of a sector kernel, for [`Group::Shift2`] and [`Group::SectorEdges`].
#[derive(Clone, Copy)]
pub struct SectorAxes<'a> {
    pub table: &'a SectorTable,
    pub offs: &'a SectorOffsets,
}

/// For each group in turn (at consecutive offsets of `w`, [`Group::len`] entries each), the
/// dot product over every other index of row `i` of `x` and row `k` of `y`, `sum_j conj(x[i,
/// j]) y[k, j]`, for every pair `(i, k)` of the group (overwritten; 0 for pairs out of
/// range). One-axis groups run on the axis of stride `s`, two-axis groups on `two`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn group_weights_impl(
    g: &Geometry,
    s: usize,
    two: Option<SectorAxes>,
    groups: &[Group],
    x: &[C],
    y: &[C],
    w: &mut [C],
    simd: bool,
) {
    let c = g.c;
    let mut rest = w;
    for gr in groups {
        let (wg, tail) = rest.split_at_mut(gr.len(c));
        rest = tail;
        wg.fill(C::new(0.0, 0.0));
        match (*gr, two) {
            (Group::Diag(_) | Group::Col(_), _) => one_axis_group(c, s, *gr, x, y, wg, simd),
            (Group::Shift2(d0, d1), Some(ax)) => shift2_group(c, ax.offs, d0, d1, x, y, wg, simd),
            (Group::SectorEdges, Some(ax)) => sector_edges_group(c, ax, x, y, wg),
            _ => {}
        }
    }
}

/// Indices `lo..hi` of `k` with `0 <= k + d < c`.
#[inline(always)]
pub(super) fn span(c: usize, d: isize) -> (usize, usize) {
    let lo = ((-d).max(0) as usize).min(c);
    let hi = ((c as isize - d.max(0)).max(0) as usize).max(lo);
    (lo, hi)
}

/// A [`Group::Diag`] or [`Group::Col`] on the axis of stride `s`.
#[inline(always)]
pub(super) fn one_axis_group(
    c: usize,
    s: usize,
    gr: Group,
    x: &[C],
    y: &[C],
    wg: &mut [C],
    simd: bool,
) {
    if c == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if simd && s == 1 {
        // SAFETY: the caller checked that the CPU has AVX2 and FMA.
        return unsafe { last_axis_group_avx2(c, gr, x, y, wg) };
    }
    let block = c * s;
    for (xb, yb) in x.chunks_exact(block).zip(y.chunks_exact(block)) {
        match gr {
            Group::Diag(d) => {
                let (lo, hi) = span(c, d);
                if lo == hi {
                    continue;
                }
                if s == 1 {
                    // The last axis: the pairs of the group run along the block.
                    let (ylo, yhi) = ((lo as isize + d) as usize, (hi as isize + d) as usize);
                    conj_mul_acc(&xb[lo..hi], &yb[ylo..yhi], &mut wg[lo..hi], simd);
                } else {
                    for k in lo..hi {
                        let n = (k as isize + d) as usize;
                        wg[k] += row_dot(&xb[k * s..(k + 1) * s], &yb[n * s..(n + 1) * s], simd);
                    }
                }
            }
            Group::Col(n) => {
                if s == 1 {
                    axpy_conj(yb[n], xb, wg);
                } else {
                    for (m, o) in wg.iter_mut().enumerate() {
                        *o += row_dot(&xb[m * s..(m + 1) * s], &yb[n * s..(n + 1) * s], simd);
                    }
                }
            }
            _ => {}
        }
    }
}

/// [`one_axis_group`] on the last axis with AVX2 + FMA: up to eight lanes of the group at a time
/// accumulated in registers over all blocks, instead of through `wg` per block. Each entry
/// takes the same fused multiply-adds in the same (block) order: [`conj_mul_acc`]'s for a
/// diagonal, [`axpy_conj`]'s for a column.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn last_axis_group_avx2(c: usize, gr: Group, x: &[C], y: &[C], wg: &mut [C]) {
    use std::arch::x86_64::*;
    let blocks = x.len().min(y.len()) / c;
    let (lo, hi, d) = match gr {
        Group::Diag(d) => {
            let (lo, hi) = span(c, d);
            (lo, hi, d)
        }
        Group::Col(_) => (0, c, 0),
        _ => return,
    };
    let wg = &mut wg[..hi];
    let (xf, yf) = (as_f64(&x[..blocks * c]), as_f64(&y[..blocks * c]));
    let vend = lo + (hi - lo) / 2 * 2;
    let mut k = lo;
    while k < vend {
        let q = ((vend - k) / 2).min(4);
        let mut acc = [_mm256_setzero_pd(); 4];
        let wp = as_f64_mut(&mut wg[k..k + 2 * q]).as_mut_ptr();
        // SAFETY (all pointer accesses below): lanes k..k + 2 q < hi of block b, and of the
        // partner lanes k + d.. (in range: `span`), lie in x, y and wg.
        unsafe {
            for (v, a) in acc.iter_mut().enumerate().take(q) {
                *a = _mm256_loadu_pd(wp.add(4 * v));
            }
            for b in 0..blocks {
                let xp = xf.as_ptr().add(2 * (b * c + k));
                match gr {
                    Group::Col(n) => {
                        let a = y[b * c + n];
                        let direct = _mm256_set_pd(-a.re, a.re, -a.re, a.re);
                        let swapped = _mm256_set1_pd(a.im);
                        for (v, s) in acc.iter_mut().enumerate().take(q) {
                            let u = _mm256_loadu_pd(xp.add(4 * v));
                            let inner = _mm256_fmadd_pd(swapped, _mm256_permute_pd(u, 0b0101), *s);
                            *s = _mm256_fmadd_pd(direct, u, inner);
                        }
                    }
                    _ => {
                        let yp = yf.as_ptr().add(2 * (b * c + k)).offset(2 * d);
                        for (v, s) in acc.iter_mut().enumerate().take(q) {
                            let (xv, yv) = (
                                _mm256_loadu_pd(xp.add(4 * v)),
                                _mm256_loadu_pd(yp.add(4 * v)),
                            );
                            *s = conj_mul_add2_avx2(xv, yv, *s);
                        }
                    }
                }
            }
            for (v, a) in acc.iter().enumerate().take(q) {
                _mm256_storeu_pd(wp.add(4 * v), *a);
            }
        }
        k += 2 * q;
    }
    for (k, o) in wg.iter_mut().enumerate().take(hi).skip(vend) {
        for b in 0..blocks {
            let u = x[b * c + k];
            match gr {
                Group::Col(n) => axpy_conj(
                    y[b * c + n],
                    std::slice::from_ref(&u),
                    std::slice::from_mut(o),
                ),
                _ => conj_mul_add(o, u, y[((b * c + k) as isize + d) as usize]),
            }
        }
    }
}

/// A [`Group::Shift2`] on a sector kernel's axes.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn shift2_group(
    c: usize,
    offs: &SectorOffsets,
    d0: isize,
    d1: isize,
    x: &[C],
    y: &[C],
    wg: &mut [C],
    simd: bool,
) {
    let (sa, sb) = (offs.stride_a, offs.stride_b);
    let ((lo0, hi0), (lo1, hi1)) = (span(c, d0), span(c, d1));
    if lo1 == hi1 {
        return;
    }
    for &base in &offs.bases {
        for k0 in lo0..hi0 {
            // Offsets of (k0, lo1) in x and of its partner (k0 + d0, lo1 + d1) in y (both in
            // range: `span`).
            let x0 = base + k0 * sa + lo1 * sb;
            let y0 = (base as isize
                + (k0 as isize + d0) * sa as isize
                + (lo1 as isize + d1) * sb as isize) as usize;
            let n = hi1 - lo1;
            let wr = &mut wg[k0 * c + lo1..k0 * c + hi1];
            if sb == 1 {
                conj_mul_acc(&x[x0..x0 + n], &y[y0..y0 + n], wr, simd);
            } else {
                for (t, o) in wr.iter_mut().enumerate() {
                    conj_mul_add(o, x[x0 + t * sb], y[y0 + t * sb]);
                }
            }
        }
    }
}

/// A [`Group::SectorEdges`] on a sector kernel's axes.
#[inline(always)]
fn sector_edges_group(c: usize, ax: SectorAxes, x: &[C], y: &[C], wg: &mut [C]) {
    let el = &ax.offs.elem;
    for &base in &ax.offs.bases {
        let mut e = 0;
        for &(start, size, _) in ax.table.blocks.iter().skip(c) {
            let (first, last) = (y[base + el[start]], y[base + el[start + size - 1]]);
            for &off in &el[start..start + size] {
                let a = x[base + off];
                conj_mul_add(&mut wg[2 * e], a, first);
                conj_mul_add(&mut wg[2 * e + 1], a, last);
                e += 1;
            }
        }
    }
}

dispatch!(simd
    /// The dot products over every other index of the row pairs of `groups` (see [`Group`]):
    /// what closed-form derivatives read (`group_weights_impl`).
    group_weights => group_weights_impl(g: &Geometry, s: usize, two: Option<SectorAxes>, groups: &[Group], x: &[C], y: &[C], w: &mut [C]));
