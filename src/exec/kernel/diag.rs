//! Diagonal one-axis kernels (Rgate, Kgate, the phases of a real core): elementwise phase
//! products along an axis and the weights of a diagonal gate's derivative.

use super::layout::Geometry;
use crate::sim::simd::{as_f64, as_f64_mut, cj, cmul_lanes, cmul_run, dispatch};
use num_complex::Complex64 as C;

/// `out = diag(d) inp` (`conj`: `diag(conj d)`) on the axis of stride `s`; `inp = None`: in
/// place on `out`. Off the last axis each run of equal factors is one [`cmul_run`] (a row of
/// `s`); on it each block is one [`cmul_lanes`].
#[inline(always)]
fn diag_mul(
    g: &Geometry,
    s: usize,
    d: &[C],
    conj: bool,
    inp: Option<&[C]>,
    out: &mut [C],
    simd: bool,
) {
    let c = g.c;
    let len = inp.map_or(out.len(), |x| x.len().min(out.len()));
    let dst = as_f64_mut(&mut out[..len]).as_mut_ptr();
    let src = inp.map_or(dst as *const f64, |x| as_f64(&x[..len]).as_ptr());
    let blocks = len / (c * s);
    if s == 1 {
        // The last axis: one factor per element, so each block is one run of `c` lanes.
        for b in 0..blocks {
            // SAFETY: the block [2 b c, 2 (b + 1) c) lies in both buffers; on the fast path
            // the caller runs with AVX2 and FMA.
            unsafe { cmul_lanes(src.add(2 * b * c), dst.add(2 * b * c), &d[..c], conj, simd) };
        }
        return;
    }
    for (n, &dn) in d[..c].iter().enumerate() {
        let dn = cj(dn, conj);
        for b in 0..blocks {
            let at = 2 * (b * c * s + n * s);
            // SAFETY: the run [at, at + 2 s) lies in both buffers (len entries each); on the
            // fast path the caller runs with AVX2 and FMA.
            unsafe { cmul_run(src.add(at), dst.add(at), s, dn, simd) };
        }
    }
}

/// `out = diag(d) inp` on the axis of stride `s`.
#[inline(always)]
pub(super) fn diag_apply_impl(
    g: &Geometry,
    s: usize,
    d: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    simd: bool,
) {
    diag_mul(g, s, d, conj, Some(inp), out, simd)
}

/// `v = diag(d) v` on the axis of stride `s`.
#[inline(always)]
pub(super) fn diag_scale_impl(g: &Geometry, s: usize, d: &[C], v: &mut [C], simd: bool) {
    diag_mul(g, s, d, false, None, v, simd)
}

/// `W[n] = sum conj(gout[..n..]) psi[..n..]`.
#[inline(always)]
pub(super) fn diag_weights_impl(g: &Geometry, s: usize, gout: &[C], psi: &[C], w: &mut [C]) {
    let block = g.c * s;
    w.fill(C::new(0.0, 0.0));
    for (gb, pb) in gout.chunks_exact(block).zip(psi.chunks_exact(block)) {
        for ((grow, prow), wv) in gb.chunks_exact(s).zip(pb.chunks_exact(s)).zip(w.iter_mut()) {
            let mut acc = C::new(0.0, 0.0);
            for (x, y) in grow.iter().zip(prow) {
                acc += x.conj() * y;
            }
            *wv += acc;
        }
    }
}

dispatch!(simd
    /// `out = diag(d) inp` on the axis of stride `s`.
    diag_apply => diag_apply_impl(g: &Geometry, s: usize, d: &[C], conj: bool, inp: &[C], out: &mut [C]));
dispatch!(simd
    /// `v = diag(d) v` in place on the axis of stride `s`.
    diag_scale => diag_scale_impl(g: &Geometry, s: usize, d: &[C], v: &mut [C]));
dispatch!(
    /// `W[n] = sum conj(gout[..n..]) psi[..n..]`.
    diag_weights => diag_weights_impl(g: &Geometry, s: usize, gout: &[C], psi: &[C], w: &mut [C]));
