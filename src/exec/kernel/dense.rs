//! Dense one-axis kernels: a `c x c` matrix on one axis of the state as complex GEMMs, a real
//! core between phases as real-matrix GEMMs, their adjoints, the weights of a dense gate's
//! derivative, and the banded maps and weights of the observables.

use super::diag::{diag_apply, diag_scale};
use super::groups::{one_axis_group, span, Group};
use super::layout::Geometry;
use super::sector::sector_scratch_len;
use crate::sim::kernel::{gemm_j, gemm_jfree, swap_j};
use crate::sim::kernel_real::{gemm_ra, gemm_rb};
use crate::sim::simd::{as_f64, as_f64_mut, axpy, cj, dispatch, row_dot};
use num_complex::Complex64 as C;

/// The `c x c` matrix a dense kernel multiplies by: `A`, `conj(A)` (`conj`), `A^H`
/// (`adjoint`) or `A^T` (both); written transposed when `transpose`.
fn effective(m: &[C], c: usize, conj: bool, adjoint: bool, transpose: bool, out: &mut [C]) {
    let flip = conj != adjoint;
    let (m, out) = (&m[..c * c], &mut out[..c * c]);
    // E[i][j] = op(A[i][j]) or op(A[j][i]) (adjoint), stored at [j][i] when transposed: the
    // output is op(A) itself when both or neither hold, else its transpose.
    if adjoint == transpose {
        for (o, &z) in out.iter_mut().zip(m) {
            *o = cj(z, flip);
        }
    } else {
        for (r, orow) in out.chunks_exact_mut(c).enumerate() {
            for (q, o) in orow.iter_mut().enumerate() {
                *o = cj(m[q * c + r], flip);
            }
        }
    }
}

/// Scratch length the dense kernels need for a state of `len` amplitudes at cutoff `c`
/// (also enough for the sector kernels: [`sector_scratch_len`]).
pub fn dense_scratch_len(len: usize, c: usize) -> usize {
    (3 * len + 2 * c * c).max(sector_scratch_len(c))
}

/// Length of a dense kernel's prepared matrices (see [`dense_prepare`]).
pub fn dense_prepared_len(c: usize) -> usize {
    // Also room for a real core's layout and phases (`dense_real_prepare`).
    2 * c * c + 2 * c
}

/// The matrices [`dense_apply_prepared`] multiplies by for matrix data `m` on the axis of
/// stride `s` (`adjoint`: for [`dense_adjoint`]): `E` as in `effective`, transposed and
/// followed by `J E^T` for the last axis (`s = 1`). A bound gate's prepared matrices do not
/// change between evaluations, so the executor makes them once per `bind_params`.
pub fn dense_prepare(c: usize, s: usize, m: &[C], conj: bool, adjoint: bool, out: &mut [C]) {
    let (e, ej) = out[..2 * c * c].split_at_mut(c * c);
    if s == 1 {
        effective(m, c, conj, adjoint, true, e);
        swap_j(e, ej);
    } else {
        effective(m, c, conj, adjoint, false, e);
    }
}

/// `out = E inp` on the axis of stride `s` with `pre` from [`dense_prepare`], as complex
/// GEMMs on the shared [`gemm_j`] kernel: the last axis (`s = 1`) is
/// `OUT (B x c) = IN E^T`, one product over all `B = len / c` rows; any other axis is
/// `OUT_b (c x s) = E IN_b` per block (with `J IN` formed in registers, [`gemm_jfree`]).
pub fn dense_apply_prepared(g: &Geometry, s: usize, pre: &[C], inp: &[C], out: &mut [C]) {
    let c = g.c;
    let (e, ej) = pre[..2 * c * c].split_at(c * c);
    apply_e(g, s, e, ej, inp, out)
}

/// The products of [`dense_apply_prepared`] with `E` and (for `s = 1`) `J E^T` given apart.
fn apply_e(g: &Geometry, s: usize, e: &[C], ej: &[C], inp: &[C], out: &mut [C]) {
    let c = g.c;
    let len = inp.len().min(out.len());
    if s == 1 {
        gemm_j(inp, e, ej, out, len / c, c, c);
    } else {
        // J IN formed in the kernel's registers (the same bits as a J copy).
        let block = c * s;
        for (ib, ob) in inp[..len]
            .chunks_exact(block)
            .zip(out.chunks_exact_mut(block))
        {
            gemm_jfree(e, ib, ob, c, c, s);
        }
    }
}

/// [`dense_prepare`] into the front of `scratch`, then [`dense_apply_prepared`].
#[allow(clippy::too_many_arguments)]
fn dense_mul(
    g: &Geometry,
    s: usize,
    m: &[C],
    conj: bool,
    adjoint: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    if s != 1 && !conj && !adjoint {
        // E is the matrix itself (and no J E^T is needed off the last axis): no copy.
        let c = g.c;
        return apply_e(g, s, &m[..c * c], &[], inp, out);
    }
    let pre = &mut scratch[..dense_prepared_len(g.c)];
    dense_prepare(g.c, s, m, conj, adjoint, pre);
    dense_apply_prepared(g, s, pre, inp, out);
}

/// `out = A inp` for a dense `c x c` matrix on the axis of stride `s` (`conj`: conj(A));
/// `scratch` of [`dense_scratch_len`].
pub fn dense_apply(
    g: &Geometry,
    s: usize,
    m: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    dense_mul(g, s, m, conj, false, inp, out, scratch)
}

/// `out = A^H inp` (the adjoint application of [`dense_apply`]).
pub fn dense_adjoint(
    g: &Geometry,
    s: usize,
    m: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    dense_mul(g, s, m, conj, true, inp, out, scratch)
}

/// `E` (`A`, or `A^T` when `adjoint`) of a real `c x c` core `A` (entry `[i][j]` at
/// `a[(i c + j) step]`; `step = 2` reads the real parts of complex matrix data) in the layout
/// [`dense_real_apply_prepared`] multiplies by on the axis of stride `s`: `E` row-major (`c^2`
/// reals) off the last axis, `E^T` with every entry twice (`2 c^2` reals, see
/// [`gemm_rb`]) on it.
pub fn real_layout(c: usize, s: usize, a: &[f64], step: usize, adjoint: bool, out: &mut [f64]) {
    let n = c * c;
    if n == 0 {
        return;
    }
    assert!(step >= 1 && a.len() > (n - 1) * step);
    let wide = if s == 1 { 2 } else { 1 };
    let out = &mut out[..wide * n];
    // The strides of `a` along the layout's rows and columns: `A` row-major, read transposed
    // for `E = A^T` and for `E^T` on the last axis (both for `(A^T)^T`).
    let transposed = adjoint != (s == 1);
    let (row, col) = if transposed {
        (step, c * step)
    } else {
        (c * step, step)
    };
    for (i, orow) in out.chunks_exact_mut(wide * c).enumerate() {
        for j in 0..c {
            // SAFETY: i, j < c, so the index is at most (n - 1) step < a.len() (asserted).
            let v = unsafe { *a.get_unchecked(i * row + j * col) };
            if s == 1 {
                // Every entry twice on the last axis (see [`gemm_rb`]).
                orow[2 * j] = v;
                orow[2 * j + 1] = v;
            } else {
                orow[j] = v;
            }
        }
    }
}

/// Prepared data of a dense kernel whose matrix is a real core between phases,
/// `U = diag(l) A diag(r)` (a real gate with Rgates and Kgates fused on either side): [`real_layout`]
/// of `A` in the first `c^2` slots, then the phases multiplied before and after `A`
/// (`c` each). `pin`, `pout`: `r` and `l` for the forward map, `conj(l)` and `conj(r)` for the
/// adjoint `U^H = diag(conj r) A^T diag(conj l)` (conjugated again on a density matrix's
/// bra axes).
pub fn dense_real_prepare(
    c: usize,
    s: usize,
    core: &[C],
    adjoint: bool,
    pin: impl Fn(usize) -> C,
    pout: impl Fn(usize) -> C,
    out: &mut [C],
) {
    let (e, ph) = out[..c * c + 2 * c].split_at_mut(c * c);
    real_layout(c, s, as_f64(&core[..c * c]), 2, adjoint, as_f64_mut(e));
    for n in 0..c {
        ph[n] = pin(n);
        ph[c + n] = pout(n);
    }
}

/// `out = diag(pout) E diag(pin) inp` on the axis of stride `s`, `pre` from
/// [`dense_real_prepare`], the phases only where `pin_on` / `pout_on` (else 1): the input
/// phased into `scratch` (`len`), then real-matrix GEMMs ([`gemm_rb`] on the last axis over all
/// rows, [`gemm_ra`] per block off it: two fused multiply-adds per entry, half the complex
/// product's), then the output phased in place.
#[allow(clippy::too_many_arguments)]
pub fn dense_real_apply_prepared(
    g: &Geometry,
    s: usize,
    pre: &[C],
    pin_on: bool,
    pout_on: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    let c = g.c;
    let len = inp.len().min(out.len());
    let (e, ph) = pre[..c * c + 2 * c].split_at(c * c);
    let src = if pin_on {
        let t = &mut scratch[..len];
        diag_apply(g, s, &ph[..c], false, &inp[..len], t);
        &*t
    } else {
        &inp[..len]
    };
    real_gemm(g, s, as_f64(e), 1, src, &mut out[..len]);
    if pout_on {
        diag_scale(g, s, &ph[c..], &mut out[..len]);
    }
}

/// `out = E inp` for `E` in [`real_layout`] (`step` between its entries off the last axis).
fn real_gemm(g: &Geometry, s: usize, e: &[f64], step: usize, inp: &[C], out: &mut [C]) {
    let c = g.c;
    let len = inp.len().min(out.len());
    if s == 1 {
        gemm_rb(inp, e, out, len / c, c, c);
    } else {
        let block = c * s;
        for (ib, ob) in inp[..len]
            .chunks_exact(block)
            .zip(out.chunks_exact_mut(block))
        {
            gemm_ra(e, step, ib, ob, c, c, s);
        }
    }
}

/// `out = A inp` (`adjoint`: `A^T inp`) for a real core's matrix data `m` (complex, imaginary
/// parts 0) on the axis of stride `s`, unprepared: the forward map off the last axis reads
/// `m` in place, the others lay it out in `scratch` first. A real core is its own conjugate,
/// so a bra axis takes the same map.
pub fn dense_real_apply(
    g: &Geometry,
    s: usize,
    m: &[C],
    adjoint: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    let c = g.c;
    if s != 1 && !adjoint {
        return real_gemm(g, s, as_f64(&m[..c * c]), 2, inp, out);
    }
    let e = as_f64_mut(&mut scratch[..c * c]);
    real_layout(c, s, as_f64(&m[..c * c]), 2, adjoint, e);
    real_gemm(g, s, e, 1, inp, out);
}

/// `W[m][n] = sum conj(gout[..m..]) psi[..n..]` on the axis of stride `s` (overwritten), as
/// one GEMM `W = conj(G) P^T` where `G`, `P` are `gout`, `psi` viewed as `c x (len / c)`
/// matrices (axis `s` as rows, every other index as columns, in the same order).
pub fn dense_weights(
    g: &Geometry,
    s: usize,
    gout: &[C],
    psi: &[C],
    w: &mut [C],
    scratch: &mut [C],
) {
    let c = g.c;
    let len = gout.len().min(psi.len());
    let cols = len / c;
    let (cg, rest) = scratch.split_at_mut(len);
    let (pt, rest) = rest.split_at_mut(len);
    let ptj = &mut rest[..len];
    let block = c * s;
    // Column index of (block b, offset t) is b * s + t; axis index m selects the row.
    for (b, (gb, pb)) in gout[..len]
        .chunks_exact(block)
        .zip(psi[..len].chunks_exact(block))
        .enumerate()
    {
        for row in 0..c {
            for t in 0..s {
                let col = b * s + t;
                cg[row * cols + col] = gb[row * s + t].conj();
                pt[col * c + row] = pb[row * s + t];
            }
        }
    }
    swap_j(pt, ptj);
    gemm_j(cg, pt, ptj, w, c, cols, c);
}

/// As [`dense_weights`] but only the entries with `|m - n| <= band` (the rest are left 0):
/// enough for banded observables (`x_phi`: band 1, its square: band 2, `n`: band 0).
#[inline(always)]
pub(super) fn dense_weights_banded_impl(
    g: &Geometry,
    s: usize,
    band: usize,
    gout: &[C],
    psi: &[C],
    w: &mut [C],
    simd: bool,
) {
    let c = g.c;
    let block = c * s;
    w.fill(C::new(0.0, 0.0));
    const ACC: usize = 256;
    if s == 1 && c > 0 && (2 * band + 1) * c <= ACC {
        // The last axis: each diagonal `n = m + d` is a closed-form group (elementwise runs
        // along the blocks, see `one_axis_group`), then spread into `w`.
        let mut acc = [C::new(0.0, 0.0); ACC];
        for (di, wd) in acc.chunks_exact_mut(c).take(2 * band + 1).enumerate() {
            let d = di as isize - band as isize;
            one_axis_group(c, 1, Group::Diag(d), gout, psi, wd, simd);
            let (lo, hi) = span(c, d);
            for m in lo..hi {
                w[m * c + (m as isize + d) as usize] = wd[m];
            }
        }
        return;
    }
    for (gb, pb) in gout.chunks_exact(block).zip(psi.chunks_exact(block)) {
        for m in 0..c {
            let grow = &gb[m * s..(m + 1) * s];
            for n in m.saturating_sub(band)..(m + band + 1).min(c) {
                let prow = &pb[n * s..(n + 1) * s];
                w[m * c + n] += if s >= 8 {
                    row_dot(grow, prow, simd)
                } else {
                    // Too short for lanes (the last axis: s = 1).
                    grow.iter().zip(prow).map(|(x, y)| x.conj() * y).sum()
                };
            }
        }
    }
}

/// `out = A inp` for a banded `A` (entries with `|m - n| > band` ignored).
#[inline(always)]
pub(super) fn dense_apply_banded_impl(
    g: &Geometry,
    s: usize,
    band: usize,
    m: &[C],
    inp: &[C],
    out: &mut [C],
) {
    let c = g.c;
    let block = c * s;
    if s == 1 {
        // The last axis: each output is one sum, kept in a register, of the same `axpy`s.
        for (ib, ob) in inp.chunks_exact(c).zip(out.chunks_exact_mut(c)) {
            for (r, o) in ob.iter_mut().enumerate() {
                let mut acc = C::new(0.0, 0.0);
                for n in r.saturating_sub(band)..(r + band + 1).min(c) {
                    let u = m[r * c + n];
                    if u != C::new(0.0, 0.0) {
                        axpy(u, &ib[n..n + 1], std::slice::from_mut(&mut acc));
                    }
                }
                *o = acc;
            }
        }
        return;
    }
    for (ib, ob) in inp.chunks_exact(block).zip(out.chunks_exact_mut(block)) {
        for r in 0..c {
            let orow = &mut ob[r * s..(r + 1) * s];
            orow.fill(C::new(0.0, 0.0));
            for n in r.saturating_sub(band)..(r + band + 1).min(c) {
                let u = m[r * c + n];
                if u != C::new(0.0, 0.0) {
                    axpy(u, &ib[n * s..(n + 1) * s], orow);
                }
            }
        }
    }
}

dispatch!(simd
    /// [`dense_weights`] restricted to `|m - n| <= band` (other entries 0).
    dense_weights_banded => dense_weights_banded_impl(g: &Geometry, s: usize, band: usize, gout: &[C], psi: &[C], w: &mut [C]));
dispatch!(
    /// `out = A inp` for a banded `A` (entries with `|m - n| > band` ignored).
    dense_apply_banded => dense_apply_banded_impl(g: &Geometry, s: usize, band: usize, m: &[C], inp: &[C], out: &mut [C]));
