//! Linear maps on a state vector viewed as a tensor of "virtual axes" (one per mode for a ket,
//! ket axes then bra axes for a density matrix), their adjoints and the weights that turn a
//! cotangent into parameter derivatives.
//!
//! Layout: row-major, axis 0 slowest, every axis of length `c` (the cutoff); a density matrix
//! `rho[i][j]` is the vector of `2M` axes `(i_0..i_{M-1}, j_0..j_{M-1})`. A gate `U` on mode `k`
//! of a density matrix is `U` on axis `k` followed by `conj(U)` on axis `M + k`
//! (`rho -> U rho U^H`), so pure and mixed states share these kernels.
//!
//! Cotangents follow `dL = Re <g, d psi>` with `<a, b> = sum conj(a_i) b_i`. For
//! `psi_out = A psi_in`: `g_in = A^H g_out` and `dL/dtheta = Re <g_out, dA/dtheta psi_in>
//! = Re sum_{mn} dA[m][n] W[m][n]` with `W[m][n] = sum conj(g_out[..m..]) psi_in[..n..]`
//! (one weight pass serves every real parameter of the gate).

use crate::sim::kernel::{as_f64, as_f64_mut, gemm_j, gemm_jfree, swap_j};
use crate::sim::kernel_real::{gemm_ra, gemm_rb};
use num_complex::Complex64 as C;

/// Which entries of a map's matrix are stored and how they act.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// `c x c` matrix on one axis, row-major `M[out][in]`.
    Dense { axis: usize },
    /// `c` diagonal entries on one axis.
    Diag { axis: usize },
    /// A two-axis map that conserves `n_a + n_b` (`diff = false`: beamsplitters) or
    /// `n_a - n_b` (`diff = true`: two-mode squeezing, loss superoperators), stored as the
    /// blocks of [`SectorTable`].
    Sector { a: usize, b: usize, diff: bool },
}

/// Block structure of a two-axis sector map at cutoff `c`: block `k` holds the pairs
/// `(n_a, n_b)` with equal `n_a + n_b` (or `n_a - n_b`), listed by increasing `n_a`.
#[derive(Clone, Debug, PartialEq)]
pub struct SectorTable {
    pub c: usize,
    pub diff: bool,
    /// Per block: (first index into `pairs`, size, offset of the block's data).
    pub blocks: Vec<(usize, usize, usize)>,
    /// All `(n_a, n_b)` pairs, block after block (`c * c` of them).
    pub pairs: Vec<(usize, usize)>,
    /// Total stored entries (sum of squared block sizes).
    pub data_len: usize,
    /// Per block, the offset of its real columns in a real prepared layout (see
    /// [`sector_real_prepare`]): `size` columns of `size` rows padded to a multiple of 8.
    pub real_offs: Vec<usize>,
    /// Length of that layout in `f64`.
    pub real_len: usize,
}

impl SectorTable {
    pub fn new(c: usize, diff: bool) -> SectorTable {
        let mut blocks = Vec::new();
        let mut pairs = Vec::with_capacity(c * c);
        let mut off = 0;
        // Sum sectors N = 0..=2c-2; difference sectors D = -(c-1)..=c-1.
        for k in 0..(2 * c).saturating_sub(1) {
            let start = pairs.len();
            for na in 0..c {
                let nb = if diff {
                    // n_a - n_b = k - (c - 1)
                    let nb = na as isize - (k as isize - (c as isize - 1));
                    if nb < 0 || nb >= c as isize {
                        continue;
                    }
                    nb as usize
                } else {
                    if k < na || k - na >= c {
                        continue;
                    }
                    k - na
                };
                pairs.push((na, nb));
            }
            let size = pairs.len() - start;
            blocks.push((start, size, off));
            off += size * size;
        }
        let mut real_offs = Vec::with_capacity(blocks.len());
        let mut real_len = 0;
        for &(_, size, _) in &blocks {
            real_offs.push(real_len);
            real_len += size * size.div_ceil(8) * 8;
        }
        SectorTable {
            c,
            diff,
            blocks,
            pairs,
            data_len: off,
            real_offs,
            real_len,
        }
    }

    /// Offset into the block data of the entry `<out_a, out_b| T |in_a, in_b>`, if it lies
    /// in a block (entries outside are structurally zero).
    pub fn index(&self, out: (usize, usize), inp: (usize, usize)) -> Option<usize> {
        let key = |p: (usize, usize)| {
            if self.diff {
                p.0 as isize - p.1 as isize + self.c as isize - 1
            } else {
                (p.0 + p.1) as isize
            }
        };
        if key(out) != key(inp) {
            return None;
        }
        let &(start, size, data) = self.blocks.get(key(out) as usize)?;
        let row = self.pairs[start..start + size]
            .iter()
            .position(|&p| p == out)?;
        let col = self.pairs[start..start + size]
            .iter()
            .position(|&p| p == inp)?;
        Some(data + row * size + col)
    }
}

/// Geometry of the vector a kernel acts on.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    pub c: usize,
    /// Number of virtual axes (`M` pure, `2M` mixed).
    pub axes: usize,
    pub len: usize,
}

impl Geometry {
    pub fn new(c: usize, axes: usize) -> Geometry {
        Geometry {
            c,
            axes,
            len: c.pow(axes as u32),
        }
    }

    pub fn stride(&self, axis: usize) -> usize {
        self.c.pow((self.axes - 1 - axis) as u32)
    }
}

/// Precomputed offsets for a sector kernel on axes (a, b): `bases` are the flat offsets of
/// all elements with `n_a = n_b = 0`, `elem[i]` the offset of `pairs[i]` from a base.
#[derive(Clone, Debug, PartialEq)]
pub struct SectorOffsets {
    pub bases: Vec<usize>,
    pub elem: Vec<usize>,
    /// Strides of axes `a` and `b` (the second mode's number operator acts along `b`).
    pub stride_a: usize,
    pub stride_b: usize,
}

impl SectorOffsets {
    pub fn new(g: &Geometry, a: usize, b: usize, table: &SectorTable) -> SectorOffsets {
        let (sa, sb) = (g.stride(a), g.stride(b));
        let bases = (0..g.len)
            .filter(|&i| (i / sa) % g.c == 0 && (i / sb) % g.c == 0)
            .collect();
        let elem = table
            .pairs
            .iter()
            .map(|&(na, nb)| na * sa + nb * sb)
            .collect();
        SectorOffsets {
            bases,
            elem,
            stride_a: sa,
            stride_b: sb,
        }
    }
}

#[inline]
fn cj(z: C, conj: bool) -> C {
    if conj {
        z.conj()
    } else {
        z
    }
}

/// `sum_k conj(u_k) x_k` on interleaved reals in eight lanes: `p[j] += u[j] x[j]` and
/// `q[j] += u[j] x[j ^ 1]` by fused multiply-adds (LLVM turns the lane arrays into AVX2
/// registers and `x[j ^ 1]` into an in-register swap), then `sum p + i (sum_even q -
/// sum_odd q)` in one fixed order, so the result does not depend on the build.
#[inline(always)]
fn dot_conj(u: &[C], x: &[C]) -> C {
    let n = u.len().min(x.len());
    let (u, x) = (as_f64(&u[..n]), as_f64(&x[..n]));
    let (mut p, mut q) = ([0.0f64; 8], [0.0f64; 8]);
    let mut uc = u.chunks_exact(8);
    let mut xc = x.chunks_exact(8);
    for (a, b) in (&mut uc).zip(&mut xc) {
        for j in 0..8 {
            p[j] = a[j].mul_add(b[j], p[j]);
            q[j] = a[j].mul_add(b[j ^ 1], q[j]);
        }
    }
    dot_conj_tail(p, q, uc.remainder(), xc.remainder())
}

/// [`dot_conj`]'s last, partial chunk `a`, `b` and its final sums, from the lane sums `p`,
/// `q` of the whole chunks: shared by its builds, so they agree bit for bit.
#[inline(always)]
fn dot_conj_tail(mut p: [f64; 8], mut q: [f64; 8], a: &[f64], b: &[f64]) -> C {
    for j in 0..a.len().min(b.len()) {
        p[j] = a[j].mul_add(b[j], p[j]);
        q[j] = a[j].mul_add(b[j ^ 1], q[j]);
    }
    let even = |v: &[f64; 8]| (v[0] + v[2]) + (v[4] + v[6]);
    let odd = |v: &[f64; 8]| (v[1] + v[3]) + (v[5] + v[7]);
    C::new(even(&p) + odd(&p), even(&q) - odd(&q))
}

/// `out[j] = fma(direct[j % 2], v[j], fma(swapped[j % 2], v[j ^ 1], out[j]))` on
/// interleaved reals, in eight-lane chunks (see [`dot_conj`]): every complex axpy below is this
/// with the right coefficients.
#[inline(always)]
fn axpy_lanes(direct: [f64; 2], swapped: [f64; 2], v: &[C], out: &mut [C]) {
    let n = v.len().min(out.len());
    let (v, o) = (as_f64(&v[..n]), as_f64_mut(&mut out[..n]));
    let mut vc = v.chunks_exact(8);
    let mut oc = o.chunks_exact_mut(8);
    for (a, y) in (&mut vc).zip(&mut oc) {
        for j in 0..8 {
            y[j] = direct[j & 1].mul_add(a[j], swapped[j & 1].mul_add(a[j ^ 1], y[j]));
        }
    }
    let (a, y) = (vc.remainder(), oc.into_remainder());
    for j in 0..a.len().min(y.len()) {
        y[j] = direct[j & 1].mul_add(a[j], swapped[j & 1].mul_add(a[j ^ 1], y[j]));
    }
}

/// `out += a * x` elementwise: `re += ar xr - ai xi`, `im += ar xi + ai xr`.
#[inline(always)]
fn axpy(a: C, x: &[C], out: &mut [C]) {
    axpy_lanes([a.re, a.re], [-a.im, a.im], x, out)
}

/// `out += conj(u) * a` elementwise: `re += ar ur + ai ui`, `im += ai ur - ar ui`.
#[inline(always)]
fn axpy_conj(a: C, u: &[C], out: &mut [C]) {
    axpy_lanes([a.re, -a.re], [a.im, a.im], u, out)
}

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
fn dense_weights_banded_impl(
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
fn dense_apply_banded_impl(g: &Geometry, s: usize, band: usize, m: &[C], inp: &[C], out: &mut [C]) {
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

/// `x d` as `re = fma(xr, dr, -(xi di))`, `im = fma(xi, dr, xr di)`: the rounding of AVX's
/// `fmaddsub`, so [`cmul_run`]'s scalar tail and SIMD body give the same bits.
#[inline(always)]
fn cmul1(x: C, d: C) -> C {
    C::new(
        x.re.mul_add(d.re, -(x.im * d.im)),
        x.im.mul_add(d.re, x.re * d.im),
    )
}

/// `dst[j] = src[j] d` for a run of `n` complex numbers (`src == dst` allowed: in place), by
/// the formula of [`cmul1`]; `simd`: AVX2 + FMA intrinsics (`fmaddsub`, the same bits).
///
/// # Safety
/// `src` and `dst` are valid for `2 n` f64 reads / writes; with `simd` the CPU has AVX2 and FMA.
#[inline(always)]
unsafe fn cmul_run(src: *const f64, dst: *mut f64, n: usize, d: C, simd: bool) {
    let mut j = 0;
    #[cfg(target_arch = "x86_64")]
    if simd {
        use std::arch::x86_64::*;
        // SAFETY: the caller's guarantees; j + 2 <= n.
        unsafe {
            let (dr, di) = (_mm256_set1_pd(d.re), _mm256_set1_pd(d.im));
            while j + 4 <= n {
                let (x0, x1) = (
                    _mm256_loadu_pd(src.add(2 * j)),
                    _mm256_loadu_pd(src.add(2 * j + 4)),
                );
                _mm256_storeu_pd(dst.add(2 * j), cmul2_avx2(x0, dr, di));
                _mm256_storeu_pd(dst.add(2 * j + 4), cmul2_avx2(x1, dr, di));
                j += 4;
            }
            while j + 2 <= n {
                let x = _mm256_loadu_pd(src.add(2 * j));
                _mm256_storeu_pd(dst.add(2 * j), cmul2_avx2(x, dr, di));
                j += 2;
            }
        }
    }
    let _ = simd;
    for q in j..n {
        // SAFETY: q < n.
        unsafe { cmul_at(src, dst, q, d) };
    }
}

/// [`cmul1`] on two complex numbers in one AVX2 register (`fmaddsub`: the same bits), the
/// factors' real and imaginary parts `dr`, `di` in both lanes of each.
///
/// # Safety
/// The CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn cmul2_avx2(
    x: std::arch::x86_64::__m256d,
    dr: std::arch::x86_64::__m256d,
    di: std::arch::x86_64::__m256d,
) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    // SAFETY: the caller's guarantee.
    unsafe {
        let t = _mm256_mul_pd(_mm256_permute_pd(x, 0b0101), di);
        _mm256_fmaddsub_pd(x, dr, t)
    }
}

/// `dst[q] = src[q] d` by [`cmul1`], one element of [`cmul_run`] and [`cmul_lanes`].
///
/// # Safety
/// `src` and `dst` are valid for `2 q + 2` f64 reads / writes.
#[inline(always)]
unsafe fn cmul_at(src: *const f64, dst: *mut f64, q: usize, d: C) {
    // SAFETY: the caller's guarantee.
    unsafe {
        let y = cmul1(C::new(*src.add(2 * q), *src.add(2 * q + 1)), d);
        *dst.add(2 * q) = y.re;
        *dst.add(2 * q + 1) = y.im;
    }
}

/// `dst[q] = src[q] d[q]` (`conj`: `conj(d[q])`) for `q < d.len()` (`src == dst` allowed), by
/// the formula of [`cmul1`] as [`cmul_run`], but with a factor per element.
///
/// # Safety
/// `src` and `dst` are valid for `2 d.len()` f64 reads / writes; with `simd` the CPU has AVX2
/// and FMA.
#[inline(always)]
unsafe fn cmul_lanes(src: *const f64, dst: *mut f64, d: &[C], conj: bool, simd: bool) {
    let n = d.len();
    let mut j = 0;
    #[cfg(target_arch = "x86_64")]
    if simd {
        use std::arch::x86_64::*;
        let dp = as_f64(d).as_ptr();
        // SAFETY: the caller's guarantees; j + 2 <= n.
        unsafe {
            let flip = _mm256_set1_pd(if conj { -0.0 } else { 0.0 });
            while j + 2 <= n {
                let x = _mm256_loadu_pd(src.add(2 * j));
                let dv = _mm256_loadu_pd(dp.add(2 * j));
                let (dr, di) = (
                    _mm256_movedup_pd(dv),
                    _mm256_xor_pd(_mm256_permute_pd(dv, 0b1111), flip),
                );
                _mm256_storeu_pd(dst.add(2 * j), cmul2_avx2(x, dr, di));
                j += 2;
            }
        }
    }
    let _ = simd;
    for (q, &dq) in d.iter().enumerate().skip(j) {
        // SAFETY: q < n.
        unsafe { cmul_at(src, dst, q, cj(dq, conj)) };
    }
}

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
fn diag_apply_impl(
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
fn diag_scale_impl(g: &Geometry, s: usize, d: &[C], v: &mut [C], simd: bool) {
    diag_mul(g, s, d, false, None, v, simd)
}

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

/// `o += conj(a) b` for one element, the real and imaginary parts each a chain of two fused
/// multiply-adds: `re = fma(ar, br, fma(ai, bi, re))`, `im = fma(ar, bi, fma(-ai, br, im))`.
/// Every conjugate multiply-accumulate of the closed forms' row dot products is this.
#[inline(always)]
fn conj_mul_add(o: &mut C, a: C, b: C) {
    o.re = a.re.mul_add(b.re, a.im.mul_add(b.im, o.re));
    o.im = a.re.mul_add(b.im, (-a.im).mul_add(b.re, o.im));
}

/// [`conj_mul_add`] elementwise; on AVX2 + FMA (`simd`, only where the CPU has them) two
/// elements per register, the same operations.
#[inline(always)]
fn conj_mul_acc(a: &[C], b: &[C], out: &mut [C], simd: bool) {
    let n = a.len().min(b.len()).min(out.len());
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if simd {
        // SAFETY: the caller checked that the CPU has AVX2 and FMA.
        done = unsafe { conj_mul_acc_avx2(&a[..n], &b[..n], &mut out[..n]) };
    }
    let _ = simd;
    for (o, (x, y)) in out[done..n]
        .iter_mut()
        .zip(a[done..n].iter().zip(&b[done..n]))
    {
        conj_mul_add(o, *x, *y);
    }
}

/// The pairs of elements of [`conj_mul_acc`] on AVX2 + FMA; returns how many elements it did.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn conj_mul_acc_avx2(a: &[C], b: &[C], out: &mut [C]) -> usize {
    use std::arch::x86_64::*;
    let n = (a.len().min(b.len()).min(out.len()) / 2) * 2;
    let (x, y, o) = (as_f64(a), as_f64(b), as_f64_mut(out));
    for k in (0..2 * n).step_by(4) {
        // SAFETY: k + 3 < 2n <= the lengths of x, y and o.
        unsafe {
            let (xv, yv) = (
                _mm256_loadu_pd(x.as_ptr().add(k)),
                _mm256_loadu_pd(y.as_ptr().add(k)),
            );
            let ov = _mm256_loadu_pd(o.as_ptr().add(k));
            _mm256_storeu_pd(o.as_mut_ptr().add(k), conj_mul_add2_avx2(xv, yv, ov));
        }
    }
    n
}

/// [`conj_mul_add`] on two complex numbers in one AVX2 register each: `o + conj(x) y` with
/// the same two fused multiply-adds per part.
///
/// # Safety
/// The CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn conj_mul_add2_avx2(
    xv: std::arch::x86_64::__m256d,
    yv: std::arch::x86_64::__m256d,
    o: std::arch::x86_64::__m256d,
) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    // SAFETY: the caller's guarantee.
    unsafe {
        let sign = _mm256_set_pd(-0.0, 0.0, -0.0, 0.0);
        let re = _mm256_movedup_pd(xv); // (ar, ar)
        let im = _mm256_xor_pd(_mm256_permute_pd(xv, 0b1111), sign); // (ai, -ai)
        let inner = _mm256_fmadd_pd(im, _mm256_permute_pd(yv, 0b0101), o); // (bi, br)
        _mm256_fmadd_pd(re, yv, inner)
    }
}

/// [`dot_conj`]'s eight lanes in two AVX2 registers each for `p` and `q` (LLVM's build of
/// the lane arrays uses four 128-bit ones), then its [`dot_conj_tail`]: the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn dot_conj_avx2(u: &[C], x: &[C]) -> C {
    use std::arch::x86_64::*;
    let n = u.len().min(x.len());
    let (u, x) = (as_f64(&u[..n]), as_f64(&x[..n]));
    let full = n / 4 * 8;
    let (mut p0, mut p1, mut q0, mut q1) = (
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
    );
    for k in (0..full).step_by(8) {
        // SAFETY: k + 7 < full <= 2 n, the length of both.
        unsafe {
            let (a0, a1) = (
                _mm256_loadu_pd(u.as_ptr().add(k)),
                _mm256_loadu_pd(u.as_ptr().add(k + 4)),
            );
            let (b0, b1) = (
                _mm256_loadu_pd(x.as_ptr().add(k)),
                _mm256_loadu_pd(x.as_ptr().add(k + 4)),
            );
            p0 = _mm256_fmadd_pd(a0, b0, p0);
            p1 = _mm256_fmadd_pd(a1, b1, p1);
            q0 = _mm256_fmadd_pd(a0, _mm256_permute_pd(b0, 0b0101), q0);
            q1 = _mm256_fmadd_pd(a1, _mm256_permute_pd(b1, 0b0101), q1);
        }
    }
    let (mut p, mut q) = ([0.0f64; 8], [0.0f64; 8]);
    // SAFETY: p and q hold eight f64 each.
    unsafe {
        _mm256_storeu_pd(p.as_mut_ptr(), p0);
        _mm256_storeu_pd(p.as_mut_ptr().add(4), p1);
        _mm256_storeu_pd(q.as_mut_ptr(), q0);
        _mm256_storeu_pd(q.as_mut_ptr().add(4), q1);
    }
    dot_conj_tail(p, q, &u[full..], &x[full..])
}

/// `sum_j conj(x_j) y_j` of two rows: in lanes when long enough (`simd`: [`dot_conj_avx2`],
/// only where the CPU has AVX2 and FMA).
#[inline(always)]
fn row_dot(x: &[C], y: &[C], simd: bool) -> C {
    if x.len() >= 8 {
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: the caller checked that the CPU has AVX2 and FMA.
            return unsafe { dot_conj_avx2(x, y) };
        }
        let _ = simd;
        dot_conj(x, y)
    } else {
        let mut acc = C::new(0.0, 0.0);
        for (a, b) in x.iter().zip(y) {
            conj_mul_add(&mut acc, *a, *b);
        }
        acc
    }
}

/// For each group in turn (at consecutive offsets of `w`, [`Group::len`] entries each), the
/// dot product over every other index of row `i` of `x` and row `k` of `y`, `sum_j conj(x[i,
/// j]) y[k, j]`, for every pair `(i, k)` of the group (overwritten; 0 for pairs out of
/// range). One-axis groups run on the axis of stride `s`, two-axis groups on `two`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn group_weights_impl(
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
fn span(c: usize, d: isize) -> (usize, usize) {
    let lo = ((-d).max(0) as usize).min(c);
    let hi = ((c as isize - d.max(0)).max(0) as usize).max(lo);
    (lo, hi)
}

/// A [`Group::Diag`] or [`Group::Col`] on the axis of stride `s`.
#[inline(always)]
fn one_axis_group(c: usize, s: usize, gr: Group, x: &[C], y: &[C], wg: &mut [C], simd: bool) {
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

/// `W[n] = sum conj(gout[..n..]) psi[..n..]`.
#[inline(always)]
fn diag_weights_impl(g: &Geometry, s: usize, gout: &[C], psi: &[C], w: &mut [C]) {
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

/// `x[i] = v[base + el[i]]`.
#[inline(always)]
fn gather(v: &[C], base: usize, el: &[usize], x: &mut [C]) {
    for (xi, &e) in x.iter_mut().zip(el) {
        *xi = v[base + e];
    }
}

/// The blocks of sector data `data` (laid out as in `table`) each transposed, into `out`:
/// what [`sector_apply_transposed`] multiplies by. A bound gate's blocks do not change between
/// evaluations, so the executor transposes them once per `bind_params`.
pub fn sector_transpose(table: &SectorTable, data: &[C], out: &mut [C]) {
    for &(_, size, doff) in &table.blocks {
        let (src, dst) = (
            &data[doff..doff + size * size],
            &mut out[doff..doff + size * size],
        );
        for r in 0..size {
            for c in 0..size {
                dst[c * size + r] = src[r * size + c];
            }
        }
    }
}

/// `out = T inp` for a sector map given its transposed blocks `data_t` (see
/// [`sector_transpose`]): per block the input entries are gathered once into `scratch` (at
/// least `2c` long), then `y = B x = sum_col x[col] B^T[col][..]` as row axpys (no horizontal
/// sums), scattered back.
#[inline(always)]
fn sector_apply_transposed_impl(
    table: &SectorTable,
    offs: &SectorOffsets,
    data_t: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    for &base in &offs.bases {
        for &(start, size, doff) in &table.blocks {
            let el = &offs.elem[start..start + size];
            let blk = &data_t[doff..doff + size * size];
            let (x, rest) = scratch.split_at_mut(size);
            let y = &mut rest[..size];
            gather(inp, base, el, x);
            y.fill(C::new(0.0, 0.0));
            for (col, xv) in blk.chunks_exact(size).zip(x.iter()) {
                if conj {
                    axpy_conj(*xv, col, y);
                } else {
                    axpy(*xv, col, y);
                }
            }
            for (yv, &eo) in y.iter().zip(el) {
                out[base + eo] = *yv;
            }
        }
    }
}

/// Scratch [`sector_apply`] needs at cutoff `c`: the transposed blocks plus `2c`.
pub fn sector_scratch_len(c: usize) -> usize {
    SectorTable::new(c, false).data_len + 2 * c
}

/// `out = T inp` for a sector map (block data laid out as in `table`): the blocks are
/// transposed into `scratch` (at least [`sector_scratch_len`]) and applied by
/// [`sector_apply_transposed`].
pub fn sector_apply(
    table: &SectorTable,
    offs: &SectorOffsets,
    data: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    let (data_t, rest) = scratch.split_at_mut(table.data_len);
    sector_transpose(table, data, data_t);
    sector_apply_transposed(table, offs, data_t, conj, inp, out, rest)
}

/// `out = T^H inp` for a sector map: per block `y = B^H x = sum_row x[row] conj(B[row][..])`,
/// which is [`sector_apply_transposed`] on the untransposed blocks with `conj` flipped (the
/// same row axpys).
pub fn sector_adjoint(
    table: &SectorTable,
    offs: &SectorOffsets,
    data: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    sector_apply_transposed(table, offs, data, !conj, inp, out, scratch)
}

/// Length (complex slots) of [`sector_real_prepare`]'s output: the real columns of `B` and
/// of `B^T` (`table.real_len` f64 each).
pub fn sector_real_prepared_len(table: &SectorTable) -> usize {
    table.real_len
}

/// For a sector map with real blocks (sector data `b` with zero imaginary parts, layout of
/// `table`): each block's columns of `B` for the forward application and of `B^T` for the
/// adjoint, rows padded with zeros to a multiple of 8 (what [`sector_apply_real`] multiplies
/// by).
pub fn sector_real_prepare(table: &SectorTable, b: &[C], out: &mut [C]) {
    let n = sector_real_prepared_len(table);
    let (fwd, adj) = as_f64_mut(&mut out[..n]).split_at_mut(table.real_len);
    for (&(_, size, doff), &ro) in table.blocks.iter().zip(&table.real_offs) {
        let pad = size.div_ceil(8) * 8;
        let blk = &b[doff..doff + size * size];
        let (fb, ab) = (&mut fwd[ro..ro + size * pad], &mut adj[ro..ro + size * pad]);
        // Column j of B^T is row j of B; column j of B is read down B's rows. Each column is
        // written whole, its padding rows as zeros.
        for j in 0..size {
            let (fcol, acol) = (
                &mut fb[j * pad..(j + 1) * pad],
                &mut ab[j * pad..(j + 1) * pad],
            );
            for i in 0..size {
                // SAFETY: i, j < size <= pad, so i size + j and j size + i < size^2 =
                // blk.len(), and i < pad = fcol.len() = acol.len().
                unsafe {
                    *fcol.get_unchecked_mut(i) = blk.get_unchecked(i * size + j).re;
                    *acol.get_unchecked_mut(i) = blk.get_unchecked(j * size + i).re;
                }
            }
            for i in size..pad {
                fcol[i] = 0.0;
                acol[i] = 0.0;
            }
        }
    }
}

/// Rows `t..t + 4Q` of a real block (`Q` = 2 or 4: eight or sixteen rows, `t + 4Q <= pad`)
/// times the gathered input into the first `4Q` entries of `ar`, `ai`: `ar[l] = fma(col_j[t +
/// l], xr[j], ar[l])` and the same for `ai` with `xi`, over `j = 0..xr.len()` in order
/// (`col_j` the block's column `j`, `pad` long); on AVX2 + FMA ([`real_tile_avx2`]) when
/// `simd` (only where the CPU has them), the same operations.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn real_tile<const Q: usize>(
    simd: bool,
    blk: &[f64],
    pad: usize,
    t: usize,
    xr: &[f64],
    xi: &[f64],
    ar: &mut [f64; 16],
    ai: &mut [f64; 16],
) {
    #[cfg(target_arch = "x86_64")]
    if simd {
        // SAFETY: the caller checked that the CPU has AVX2 and FMA.
        return unsafe { real_tile_avx2::<Q>(blk, pad, t, xr, xi, ar, ai) };
    }
    let _ = simd;
    let rows = 4 * Q;
    ar[..rows].fill(0.0);
    ai[..rows].fill(0.0);
    for (j, (&x, &y)) in xr.iter().zip(xi).enumerate() {
        let col = &blk[j * pad + t..j * pad + t + rows];
        for l in 0..rows {
            ar[l] = col[l].mul_add(x, ar[l]);
            ai[l] = col[l].mul_add(y, ai[l]);
        }
    }
}

/// [`real_tile`] on AVX2 + FMA, the rows in `Q` registers each for `ar` and `ai` (sixteen rows:
/// eight independent accumulators, so the fused multiply-adds overlap): the same operations in
/// the same order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn real_tile_avx2<const Q: usize>(
    blk: &[f64],
    pad: usize,
    t: usize,
    xr: &[f64],
    xi: &[f64],
    ar: &mut [f64; 16],
    ai: &mut [f64; 16],
) {
    use std::arch::x86_64::*;
    assert!(Q <= 4 && xr.len() == xi.len() && t + 4 * Q <= pad && blk.len() >= xr.len() * pad);
    let mut r = [_mm256_setzero_pd(); Q];
    let mut i = [_mm256_setzero_pd(); Q];
    for (j, (&x, &y)) in xr.iter().zip(xi).enumerate() {
        // SAFETY: j pad + t + 4Q - 1 < (j + 1) pad <= blk.len() (asserted above).
        unsafe {
            let col = blk.as_ptr().add(j * pad + t);
            let (bx, by) = (_mm256_set1_pd(x), _mm256_set1_pd(y));
            for q in 0..Q {
                let cq = _mm256_loadu_pd(col.add(4 * q));
                r[q] = _mm256_fmadd_pd(cq, bx, r[q]);
                i[q] = _mm256_fmadd_pd(cq, by, i[q]);
            }
        }
    }
    for q in 0..Q {
        // SAFETY: 4q + 3 < 4Q <= 16, the arrays' length.
        unsafe {
            _mm256_storeu_pd(ar.as_mut_ptr().add(4 * q), r[q]);
            _mm256_storeu_pd(ai.as_mut_ptr().add(4 * q), i[q]);
        }
    }
}

/// [`sector_apply_real`] with its tiles on AVX2 + FMA (`simd`, only where the CPU has them)
/// or portable.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sector_apply_real_body(
    table: &SectorTable,
    offs: &SectorOffsets,
    pre: &[C],
    adjoint: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
    simd: bool,
) {
    let c = table.c;
    let all = as_f64(&pre[..table.real_len]);
    let cols = if adjoint {
        &all[table.real_len..]
    } else {
        &all[..table.real_len]
    };
    let xs = as_f64_mut(&mut scratch[..c]);
    // Every pair's offset from a base is at most that of (c - 1, c - 1).
    let last = offs.elem.iter().copied().max().unwrap_or(0);
    let len = inp.len().min(out.len());
    for &base in &offs.bases {
        assert!(base + last < len);
        for (&(start, size, _), &ro) in table.blocks.iter().zip(&table.real_offs) {
            let pad = size.div_ceil(8) * 8;
            let el = &offs.elem[start..start + size];
            let (xr, xi) = xs.split_at_mut(size);
            for k in 0..size {
                // SAFETY: k < size = el.len() = xr.len() = xi.len(), and base + el[k] <=
                // base + last < inp.len() (asserted above).
                unsafe {
                    let z = *inp.get_unchecked(base + *el.get_unchecked(k));
                    *xr.get_unchecked_mut(k) = z.re;
                    *xi.get_unchecked_mut(k) = z.im;
                }
            }
            let blk = &cols[ro..ro + size * pad];
            let (xr, xi) = (&xr[..size], &xi[..size]);
            let (mut ar, mut ai) = ([0.0f64; 16], [0.0f64; 16]);
            let mut t = 0;
            while t < pad {
                // Sixteen rows at a time where the block has them (twice the independent
                // accumulators, the same operations per row), else eight.
                let rows = if t + 16 <= pad {
                    real_tile::<4>(simd, blk, pad, t, xr, xi, &mut ar, &mut ai);
                    16
                } else {
                    real_tile::<2>(simd, blk, pad, t, xr, xi, &mut ar, &mut ai);
                    8
                };
                for l in 0..rows.min(size - t) {
                    // SAFETY: t + l < size = el.len(), l < 16, and base + el[t + l] <= base +
                    // last < out.len() (asserted above).
                    unsafe {
                        let at = base + *el.get_unchecked(t + l);
                        *out.get_unchecked_mut(at) = C::new(ar[l], ai[l]);
                    }
                }
                t += rows;
            }
        }
    }
}

/// Block weights `W[row][col] = sum conj(gout[row]) psi[col]` in the layout of the data
/// (`psi`'s block gathered into `scratch`, at least `c` long).
#[inline(always)]
fn sector_weights_impl(
    table: &SectorTable,
    offs: &SectorOffsets,
    gout: &[C],
    psi: &[C],
    w: &mut [C],
    scratch: &mut [C],
) {
    w.fill(C::new(0.0, 0.0));
    for &base in &offs.bases {
        for &(start, size, doff) in &table.blocks {
            let el = &offs.elem[start..start + size];
            let wb = &mut w[doff..doff + size * size];
            let x = &mut scratch[..size];
            gather(psi, base, el, x);
            for (wrow, &eo) in wb.chunks_exact_mut(size).zip(el) {
                axpy(gout[base + eo].conj(), x, wrow);
            }
        }
    }
}

/// Public kernels: each runs its `_impl` body compiled for AVX2+FMA when the CPU has them
/// (checked at run time, so the binary stays portable), else the baseline build. Same
/// arithmetic in both (every `mul_add` is a correctly rounded fused multiply-add, in hardware
/// or in libm), so results do not depend on the CPU.
macro_rules! dispatch {
    ($(#[$doc:meta])* $name:ident => $imp:ident ( $($arg:ident : $ty:ty),* )) => {
        dispatch!(@build $(#[$doc])* $name ($($arg: $ty),*) -> (),
            $imp($($arg),*), $imp($($arg),*));
    };
    ($(#[$doc:meta])* $name:ident => $imp:ident ( $($arg:ident : $ty:ty),* ) -> $ret:ty) => {
        dispatch!(@build $(#[$doc])* $name ($($arg: $ty),*) -> $ret,
            $imp($($arg),*), $imp($($arg),*));
    };
    // A body that takes a `simd` flag (explicit AVX2 + FMA intrinsics inside, which it may
    // only run where the CPU has them): `true` in the AVX2 + FMA build, `false` in the
    // baseline one, the same operations in the same order either way.
    (simd $(#[$doc:meta])* $name:ident => $imp:ident ( $($arg:ident : $ty:ty),* )) => {
        dispatch!(@build $(#[$doc])* $name ($($arg: $ty),*) -> (),
            $imp($($arg,)* true), $imp($($arg,)* false));
    };
    (simd $(#[$doc:meta])* $name:ident => $imp:ident ( $($arg:ident : $ty:ty),* ) -> $ret:ty) => {
        dispatch!(@build $(#[$doc])* $name ($($arg: $ty),*) -> $ret,
            $imp($($arg,)* true), $imp($($arg,)* false));
    };
    (@build $(#[$doc:meta])* $name:ident ( $($arg:ident : $ty:ty),* ) -> $ret:ty,
     $fast:expr, $slow:expr) => {
        $(#[$doc])*
        #[allow(clippy::too_many_arguments)]
        pub fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    #[target_feature(enable = "avx2,fma")]
                    #[allow(clippy::too_many_arguments)]
                    fn fast($($arg: $ty),*) -> $ret {
                        $fast
                    }
                    // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                    return unsafe { fast($($arg),*) };
                }
            }
            $slow
        }
    };
}

dispatch!(simd
    /// The dot products over every other index of the row pairs of `groups` (see [`Group`]):
    /// what closed-form derivatives read (`group_weights_impl`).
    group_weights => group_weights_impl(g: &Geometry, s: usize, two: Option<SectorAxes>, groups: &[Group], x: &[C], y: &[C], w: &mut [C]));
dispatch!(simd
    /// `out = B inp` (`adjoint`: `B^T inp`, the adjoint of a real map, and the conjugate maps
    /// are the same) for a sector map with real blocks, `pre` from [`sector_real_prepare`]: per
    /// block the input gathered into real and imaginary parts, eight rows at a time accumulated
    /// in registers over the real columns (two fused multiply-adds per entry, half the complex
    /// form's). `scratch`: at least `c`.
    sector_apply_real => sector_apply_real_body(table: &SectorTable, offs: &SectorOffsets, pre: &[C], adjoint: bool, inp: &[C], out: &mut [C], scratch: &mut [C]));

dispatch!(simd
    /// [`dense_weights`] restricted to `|m - n| <= band` (other entries 0).
    dense_weights_banded => dense_weights_banded_impl(g: &Geometry, s: usize, band: usize, gout: &[C], psi: &[C], w: &mut [C]));
dispatch!(
    /// `out = A inp` for a banded `A` (entries with `|m - n| > band` ignored).
    dense_apply_banded => dense_apply_banded_impl(g: &Geometry, s: usize, band: usize, m: &[C], inp: &[C], out: &mut [C]));
dispatch!(simd
    /// `out = diag(d) inp` on the axis of stride `s`.
    diag_apply => diag_apply_impl(g: &Geometry, s: usize, d: &[C], conj: bool, inp: &[C], out: &mut [C]));
dispatch!(simd
    /// `v = diag(d) v` in place on the axis of stride `s`.
    diag_scale => diag_scale_impl(g: &Geometry, s: usize, d: &[C], v: &mut [C]));
dispatch!(
    /// `W[n] = sum conj(gout[..n..]) psi[..n..]`.
    diag_weights => diag_weights_impl(g: &Geometry, s: usize, gout: &[C], psi: &[C], w: &mut [C]));
dispatch!(simd
    /// `Re sum dA ∘ W` (with `conj`: `Re sum conj(dA) ∘ W`): a parameter derivative from weights.
    contract => contract_impl(da: &[C], w: &[C], conj: bool) -> f64);

dispatch!(
    /// `out = T inp` for a sector map given its transposed blocks (see [`sector_transpose`]).
    sector_apply_transposed => sector_apply_transposed_impl(table: &SectorTable, offs: &SectorOffsets, data_t: &[C], conj: bool, inp: &[C], out: &mut [C], scratch: &mut [C]));
dispatch!(
    /// Block weights `W[row][col] = sum conj(gout[row]) psi[col]` in the layout of the data.
    sector_weights => sector_weights_impl(table: &SectorTable, offs: &SectorOffsets, gout: &[C], psi: &[C], w: &mut [C], scratch: &mut [C]));

/// `Re sum dA ∘ W` (with `conj`: `Re sum conj(dA) ∘ W`): a parameter derivative from weights.
/// On interleaved reals `Re(a b) = ar br - ai bi` (`+ ai bi` for `conj(a) b`): sixteen lane
/// sums of elementwise fused multiply-adds, even lanes added and odd lanes subtracted (or
/// added), in a fixed order so results do not depend on the build.
#[inline(always)]
fn contract_impl(da: &[C], w: &[C], conj: bool, simd: bool) -> f64 {
    let n = da.len().min(w.len());
    let (a, b) = (as_f64(&da[..n]), as_f64(&w[..n]));
    let mut p = [0.0f64; 16];
    let full = n / 8 * 16;
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if simd {
        // SAFETY: the caller checked that the CPU has AVX2 and FMA.
        unsafe { contract_lanes_avx2(&a[..full], &b[..full], &mut p) };
        done = full;
    }
    let _ = simd;
    for (x, y) in a[done..full]
        .chunks_exact(16)
        .zip(b[done..full].chunks_exact(16))
    {
        for j in 0..16 {
            p[j] = x[j].mul_add(y[j], p[j]);
        }
    }
    for (j, (x, y)) in a[full..].iter().zip(&b[full..]).enumerate() {
        p[j] = x.mul_add(*y, p[j]);
    }
    // Lane sums in a fixed tree: four registers of four lanes, then even and odd lanes.
    let lane = |j: usize| (p[j] + p[j + 4]) + (p[j + 8] + p[j + 12]);
    let even = lane(0) + lane(2);
    let odd = lane(1) + lane(3);
    if conj {
        even + odd
    } else {
        even - odd
    }
}

/// [`contract_impl`]'s sixteen lane sums over whole chunks in four AVX2 registers (LLVM's
/// build of the lane array uses 128-bit ones): the same fused multiply-adds per lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn contract_lanes_avx2(a: &[f64], b: &[f64], p: &mut [f64; 16]) {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len()) / 16 * 16;
    let mut acc = [_mm256_setzero_pd(); 4];
    for k in (0..n).step_by(16) {
        for (q, s) in acc.iter_mut().enumerate() {
            // SAFETY: k + 4 q + 3 < n <= the lengths of a and b.
            unsafe {
                let (x, y) = (
                    _mm256_loadu_pd(a.as_ptr().add(k + 4 * q)),
                    _mm256_loadu_pd(b.as_ptr().add(k + 4 * q)),
                );
                *s = _mm256_fmadd_pd(x, y, *s);
            }
        }
    }
    for (q, s) in acc.iter().enumerate() {
        // SAFETY: 4 q + 3 < 16.
        unsafe { _mm256_storeu_pd(p.as_mut_ptr().add(4 * q), *s) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rnd(r: &mut ChaCha8Rng, n: usize) -> Vec<C> {
        (0..n)
            .map(|_| C::new(r.random::<f64>() - 0.5, r.random::<f64>() - 0.5))
            .collect()
    }

    /// The exact bits of a complex vector, to compare builds.
    fn bits(v: &[C]) -> Vec<(u64, u64)> {
        v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
    }

    /// Index digits of flat index `i`.
    fn digits(g: &Geometry, i: usize) -> Vec<usize> {
        (0..g.axes).map(|a| (i / g.stride(a)) % g.c).collect()
    }

    /// Naive reference: full matrix element of a map given by `f(out_digits, in_digits)`.
    fn naive(g: &Geometry, f: &dyn Fn(&[usize], &[usize]) -> C, inp: &[C]) -> Vec<C> {
        (0..g.len)
            .map(|i| {
                let di = digits(g, i);
                (0..g.len).map(|j| f(&di, &digits(g, j)) * inp[j]).sum()
            })
            .collect()
    }

    fn close(a: &[C], b: &[C]) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).norm() < 1e-12, "{x} vs {y}");
        }
    }

    /// A real core between phases, `U = diag(l) A diag(r)`, prepared and unprepared, forward
    /// and adjoint, on every axis of a ket and with `conj` (a bra axis), equals the complex
    /// kernel on the composed matrix; `diag_scale` equals `diag_apply`.
    #[test]
    fn real_core_kernels_match_the_complex_kernels() {
        let mut r = ChaCha8Rng::seed_from_u64(11);
        for (c, axes) in [(5usize, 3usize), (16, 2), (3, 1)] {
            let g = Geometry::new(c, axes);
            let inp = rnd(&mut r, g.len);
            let a: Vec<C> = rnd(&mut r, c * c)
                .iter()
                .map(|z| C::new(z.re, 0.0))
                .collect();
            let phase = |k: f64| -> Vec<C> {
                (0..c)
                    .map(|n| C::from_polar(1.0, k * n as f64 + 0.2))
                    .collect()
            };
            let (l, rr) = (phase(0.7), phase(-1.3));
            let one = vec![C::new(1.0, 0.0); c];
            let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, c)];
            let mut pre = vec![C::new(0.0, 0.0); dense_prepared_len(c)];
            let (mut want, mut got) = (vec![C::default(); g.len], vec![C::default(); g.len]);
            for axis in 0..axes {
                let s = g.stride(axis);
                for (left, right) in [(false, false), (true, false), (false, true), (true, true)] {
                    let lv = if left { &l } else { &one };
                    let rv = if right { &rr } else { &one };
                    let u: Vec<C> = (0..c * c).map(|i| lv[i / c] * a[i] * rv[i % c]).collect();
                    for conj in [false, true] {
                        let cj2 = |v: &[C], on: bool, n: usize| if on { v[n].conj() } else { v[n] };
                        dense_apply(&g, s, &u, conj, &inp, &mut want, &mut ks);
                        let (pin, pout) = (|n| cj2(rv, conj, n), |n| cj2(lv, conj, n));
                        dense_real_prepare(c, s, &a, false, pin, pout, &mut pre);
                        dense_real_apply_prepared(
                            &g, s, &pre, right, left, &inp, &mut got, &mut ks,
                        );
                        close(&got, &want);
                        dense_adjoint(&g, s, &u, conj, &inp, &mut want, &mut ks);
                        let (pin, pout) = (|n| cj2(lv, !conj, n), |n| cj2(rv, !conj, n));
                        dense_real_prepare(c, s, &a, true, pin, pout, &mut pre);
                        dense_real_apply_prepared(
                            &g, s, &pre, left, right, &inp, &mut got, &mut ks,
                        );
                        close(&got, &want);
                    }
                }
                for adjoint in [false, true] {
                    if adjoint {
                        dense_adjoint(&g, s, &a, false, &inp, &mut want, &mut ks);
                    } else {
                        dense_apply(&g, s, &a, false, &inp, &mut want, &mut ks);
                    }
                    dense_real_apply(&g, s, &a, adjoint, &inp, &mut got, &mut ks);
                    close(&got, &want);
                }
                diag_apply(&g, s, &l, false, &inp, &mut want);
                got.copy_from_slice(&inp);
                diag_scale(&g, s, &l, &mut got);
                assert_eq!(got, want);
            }
        }
    }

    /// The real sector kernel on `real` blocks: the dispatched build equals its baseline bit
    /// for bit, and both equal the complex sector kernel's values (forward and adjoint).
    fn assert_real_sector_kernel(
        t: &SectorTable,
        offs: &SectorOffsets,
        len: usize,
        real: &[C],
        inp: &[C],
    ) {
        let mut pre = vec![C::new(0.0, 0.0); sector_real_prepared_len(t)];
        sector_real_prepare(t, real, &mut pre);
        let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(len, t.c)];
        for adjoint in [false, true] {
            let (mut a, mut b, mut want) = (
                vec![C::new(0.0, 0.0); len],
                vec![C::new(0.0, 0.0); len],
                vec![C::new(0.0, 0.0); len],
            );
            sector_apply_real(t, offs, &pre, adjoint, inp, &mut a, &mut ks);
            sector_apply_real_body(t, offs, &pre, adjoint, inp, &mut b, &mut ks, false);
            assert_eq!(bits(&a), bits(&b), "adjoint {adjoint}");
            if adjoint {
                sector_adjoint(t, offs, real, false, inp, &mut want, &mut ks);
            } else {
                sector_apply(t, offs, real, false, inp, &mut want, &mut ks);
            }
            for (x, y) in a.iter().zip(&want) {
                assert!(
                    (x - y).norm() < 1e-12,
                    "real sector kernel (adjoint {adjoint})"
                );
            }
        }
    }

    /// The real sector kernel at a cutoff whose blocks take the sixteen-row tiles too (sizes
    /// up to 16, padded to 16).
    #[test]
    fn real_sector_kernel_builds_agree_with_sixteen_row_blocks() {
        let mut r = ChaCha8Rng::seed_from_u64(5);
        let g = Geometry::new(16, 2);
        let t = SectorTable::new(16, false);
        let offs = SectorOffsets::new(&g, 0, 1, &t);
        let real: Vec<C> = rnd(&mut r, t.data_len)
            .iter()
            .map(|z| C::new(z.re, 0.0))
            .collect();
        let inp = rnd(&mut r, g.len);
        assert_real_sector_kernel(&t, &offs, g.len, &real, &inp);
    }

    /// The AVX2 builds of the group weights (register accumulation on the last axis, AVX2 row
    /// dot products off it), their contraction, the banded weights and the phase passes give the baseline's bits
    /// at cutoffs with eight-lane rows and odd tails.
    #[test]
    fn simd_group_weights_and_phase_passes_match_the_baseline_bits() {
        let mut r = ChaCha8Rng::seed_from_u64(11);
        for c in [9, 16] {
            let g = Geometry::new(c, 3);
            let (x, y) = (rnd(&mut r, g.len), rnd(&mut r, g.len));
            let d = rnd(&mut r, c);
            let groups = [
                Group::Diag(0),
                Group::Diag(-1),
                Group::Diag(2),
                Group::Col(c - 1),
                Group::Col(0),
            ];
            for s in [1, c, c * c] {
                let (mut fast, mut base) =
                    (vec![C::new(0.0, 0.0); 5 * c], vec![C::new(0.0, 0.0); 5 * c]);
                group_weights(&g, s, None, &groups, &x, &y, &mut fast);
                group_weights_impl(&g, s, None, &groups, &x, &y, &mut base, false);
                assert_eq!(bits(&fast), bits(&base), "group weights c={c} s={s}");
                for conj in [false, true] {
                    let (got, want) = (
                        contract(&fast, &x, conj),
                        contract_impl(&fast, &x, conj, false),
                    );
                    assert_eq!(got.to_bits(), want.to_bits(), "contract c={c} conj={conj}");
                }
                let (mut wa, mut wb) =
                    (vec![C::new(0.0, 0.0); c * c], vec![C::new(0.0, 0.0); c * c]);
                dense_weights_banded(&g, s, 2, &x, &y, &mut wa);
                dense_weights_banded_impl(&g, s, 2, &x, &y, &mut wb, false);
                assert_eq!(bits(&wa), bits(&wb), "banded weights c={c} s={s}");
                for conj in [false, true] {
                    let (mut a, mut b) =
                        (vec![C::new(0.0, 0.0); g.len], vec![C::new(0.0, 0.0); g.len]);
                    diag_apply(&g, s, &d, conj, &x, &mut a);
                    diag_apply_impl(&g, s, &d, conj, &x, &mut b, false);
                    assert_eq!(bits(&a), bits(&b), "diag_apply c={c} s={s} conj={conj}");
                }
                let (mut a, mut b) = (x.clone(), x.clone());
                diag_scale(&g, s, &d, &mut a);
                diag_scale_impl(&g, s, &d, &mut b, false);
                assert_eq!(bits(&a), bits(&b), "diag_scale c={c} s={s}");
            }
        }
    }

    /// The banded map on the last axis (one sum per output in a register) gives the bits of
    /// the row form it replaced: an `axpy` of each nonzero band entry into the output, in
    /// order from 0, with the band's zeros skipped.
    #[test]
    fn banded_map_on_the_last_axis_keeps_the_row_form_bits() {
        let mut r = ChaCha8Rng::seed_from_u64(13);
        for c in [5, 16] {
            let g = Geometry::new(c, 2);
            let inp = rnd(&mut r, g.len);
            let mut m = rnd(&mut r, c * c);
            m[c + 1] = C::new(0.0, 0.0);
            for band in [1, 2] {
                let mut got = vec![C::new(0.0, 0.0); g.len];
                dense_apply_banded(&g, 1, band, &m, &inp, &mut got);
                let mut want = vec![C::new(0.0, 0.0); g.len];
                for (ib, ob) in inp.chunks_exact(c).zip(want.chunks_exact_mut(c)) {
                    for row in 0..c {
                        for n in row.saturating_sub(band)..(row + band + 1).min(c) {
                            if m[row * c + n] != C::new(0.0, 0.0) {
                                axpy(m[row * c + n], &ib[n..n + 1], &mut ob[row..row + 1]);
                            }
                        }
                    }
                }
                assert_eq!(bits(&got), bits(&want), "c={c} band={band}");
            }
        }
    }

    #[test]
    fn kernels_match_naive_full_matrices() {
        let mut r = ChaCha8Rng::seed_from_u64(7);
        let g = Geometry::new(3, 3);
        let inp = rnd(&mut r, g.len);
        let gout = rnd(&mut r, g.len);
        let m = rnd(&mut r, 9);
        for axis in 0..3 {
            for conj in [false, true] {
                let s = g.stride(axis);
                let others_eq = |o: &[usize], i: &[usize], skip: &[usize]| {
                    (0..3).all(|a| skip.contains(&a) || o[a] == i[a])
                };
                let f = |o: &[usize], i: &[usize]| {
                    if others_eq(o, i, &[axis]) {
                        cj(m[o[axis] * 3 + i[axis]], conj)
                    } else {
                        C::new(0.0, 0.0)
                    }
                };
                let mut out = vec![C::new(0.0, 0.0); g.len];
                let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, 3)];
                dense_apply(&g, s, &m, conj, &inp, &mut out, &mut ks);
                close(&out, &naive(&g, &f, &inp));
                // adjoint: <gout, A inp> = <A^H gout, inp>
                let mut adj = vec![C::new(0.0, 0.0); g.len];
                dense_adjoint(&g, s, &m, conj, &gout, &mut adj, &mut ks);
                let lhs: C = gout.iter().zip(&out).map(|(a, b)| a.conj() * b).sum();
                let rhs: C = adj.iter().zip(&inp).map(|(a, b)| a.conj() * b).sum();
                assert!((lhs - rhs).norm() < 1e-12);
                // weights: Re<gout, A inp> = contract(A, W)
                let mut w = vec![C::new(0.0, 0.0); 9];
                dense_weights(&g, s, &gout, &inp, &mut w, &mut ks);
                assert!((contract(&m, &w, conj) - lhs.re).abs() < 1e-12);
                // diagonal
                let d = &m[..3];
                let fd = |o: &[usize], i: &[usize]| {
                    if others_eq(o, i, &[]) {
                        cj(d[o[axis]], conj)
                    } else {
                        C::new(0.0, 0.0)
                    }
                };
                diag_apply(&g, s, d, conj, &inp, &mut out);
                close(&out, &naive(&g, &fd, &inp));
                let mut wd = vec![C::new(0.0, 0.0); 3];
                diag_weights(&g, s, &gout, &inp, &mut wd);
                let lhs: C = gout.iter().zip(&out).map(|(a, b)| a.conj() * b).sum();
                assert!((contract(d, &wd, conj) - lhs.re).abs() < 1e-12);
            }
        }
        // sectors on axes (2, 0) and (0, 1), both structures
        for diff in [false, true] {
            let t = SectorTable::new(3, diff);
            assert_eq!(t.pairs.len(), 9);
            let data = rnd(&mut r, t.data_len);
            let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, 3)];
            for (a, b) in [(2usize, 0usize), (0, 1)] {
                let offs = SectorOffsets::new(&g, a, b, &t);
                for conj in [false, true] {
                    let f = |o: &[usize], i: &[usize]| {
                        let rest = (0..3).all(|x| x == a || x == b || o[x] == i[x]);
                        match t.index((o[a], o[b]), (i[a], i[b])) {
                            Some(k) if rest => cj(data[k], conj),
                            _ => C::new(0.0, 0.0),
                        }
                    };
                    let mut out = vec![C::new(0.0, 0.0); g.len];
                    sector_apply(&t, &offs, &data, conj, &inp, &mut out, &mut ks);
                    close(&out, &naive(&g, &f, &inp));
                    let mut adj = vec![C::new(0.0, 0.0); g.len];
                    sector_adjoint(&t, &offs, &data, conj, &gout, &mut adj, &mut ks);
                    let lhs: C = gout.iter().zip(&out).map(|(x, y)| x.conj() * y).sum();
                    let rhs: C = adj.iter().zip(&inp).map(|(x, y)| x.conj() * y).sum();
                    assert!((lhs - rhs).norm() < 1e-12);
                    let mut w = vec![C::new(0.0, 0.0); t.data_len];
                    sector_weights(&t, &offs, &gout, &inp, &mut w, &mut ks);
                    assert!((contract(&data, &w, conj) - lhs.re).abs() < 1e-12);
                }
            }
        }
    }

    /// Each dispatched kernel (AVX2+FMA build) against its `_impl` body in the baseline build
    /// (where `mul_add` is libm's correctly rounded `fma`): the same bits.
    #[test]
    fn dispatched_kernels_are_bit_identical_to_baseline_bodies() {
        let mut r = ChaCha8Rng::seed_from_u64(11);
        let g = Geometry::new(5, 3);
        let (inp, gout) = (rnd(&mut r, g.len), rnd(&mut r, g.len));
        let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, 5)];
        let mut ks2 = ks.clone();
        for diff in [false, true] {
            let t = SectorTable::new(5, diff);
            let data = rnd(&mut r, t.data_len);
            let mut data_t = vec![C::new(0.0, 0.0); t.data_len];
            sector_transpose(&t, &data, &mut data_t);
            let offs = SectorOffsets::new(&g, 0, 2, &t);
            for conj in [false, true] {
                let (mut a, mut b) = (vec![C::new(0.0, 0.0); g.len], vec![C::new(0.0, 0.0); g.len]);
                sector_apply_transposed(&t, &offs, &data_t, conj, &inp, &mut a, &mut ks);
                sector_apply_transposed_impl(&t, &offs, &data_t, conj, &inp, &mut b, &mut ks2);
                assert_eq!(bits(&a), bits(&b));
                sector_adjoint(&t, &offs, &data, conj, &gout, &mut a, &mut ks);
                sector_apply_transposed_impl(&t, &offs, &data, !conj, &gout, &mut b, &mut ks2);
                assert_eq!(bits(&a), bits(&b));
                let contracted = contract(&data, &inp[..t.data_len], conj);
                let baseline = contract_impl(&data, &inp[..t.data_len], conj, false);
                assert_eq!(contracted.to_bits(), baseline.to_bits());
            }
            let (mut wa, mut wb) = (
                vec![C::new(0.0, 0.0); t.data_len],
                vec![C::new(0.0, 0.0); t.data_len],
            );
            sector_weights(&t, &offs, &gout, &inp, &mut wa, &mut ks);
            sector_weights_impl(&t, &offs, &gout, &inp, &mut wb, &mut ks2);
            assert_eq!(bits(&wa), bits(&wb));
            if !t.diff {
                // Real blocks: both tile builds give the same bits, and the complex kernels'
                // values (forward and adjoint).
                let real: Vec<C> = data.iter().map(|z| C::new(z.re, 0.0)).collect();
                assert_real_sector_kernel(&t, &offs, g.len, &real, &inp);
                // Two-axis groups: dispatched against baseline, and against the definition.
                let two = Some(SectorAxes {
                    table: &t,
                    offs: &offs,
                });
                let groups = [
                    Group::Shift2(1, -1),
                    Group::Shift2(-1, 1),
                    Group::SectorEdges,
                ];
                let n: usize = groups.iter().map(|gr| gr.len(5)).sum();
                let (mut fast, mut base) = (vec![C::new(0.0, 0.0); n], vec![C::new(0.0, 0.0); n]);
                group_weights(&g, 5, two, &groups, &gout, &inp, &mut fast);
                group_weights_impl(&g, 5, two, &groups, &gout, &inp, &mut base, false);
                assert_eq!(bits(&fast), bits(&base));
                let pair = |a: usize, b: usize| -> C {
                    offs.bases
                        .iter()
                        .map(|&o| gout[o + a].conj() * inp[o + b])
                        .sum()
                };
                let (sa, sb) = (offs.stride_a, offs.stride_b);
                for (e, w) in fast[..25].iter().enumerate() {
                    let (q0, q1) = (e / 5, e % 5);
                    let want = if q0 + 1 < 5 && q1 >= 1 {
                        pair(q0 * sa + q1 * sb, (q0 + 1) * sa + (q1 - 1) * sb)
                    } else {
                        C::new(0.0, 0.0)
                    };
                    assert!((w - want).norm() < 1e-12, "shift (1, -1) entry {e}");
                }
                let mut e = 50;
                for &(start, size, _) in t.blocks.iter().skip(5) {
                    let (first, last) = (offs.elem[start], offs.elem[start + size - 1]);
                    for &m in &offs.elem[start..start + size] {
                        assert!((fast[e] - pair(m, first)).norm() < 1e-12);
                        assert!((fast[e + 1] - pair(m, last)).norm() < 1e-12);
                        e += 2;
                    }
                }
                assert_eq!(e, n);
            }
        }
        let m = rnd(&mut r, 25);
        for s in [1, 5, 25] {
            let groups = [
                Group::Diag(0),
                Group::Diag(-2),
                Group::Diag(1),
                Group::Col(4),
                Group::Col(0),
            ];
            let (mut fast, mut base) = (vec![C::new(0.0, 0.0); 25], vec![C::new(0.0, 0.0); 25]);
            group_weights(&g, s, None, &groups, &gout, &inp, &mut fast);
            group_weights_impl(&g, s, None, &groups, &gout, &inp, &mut base, false);
            assert_eq!(bits(&fast), bits(&base));
            // and the values: sum over the other digits of conj(gout[.., i, ..]) inp[.., k, ..]
            for (gi, gr) in groups.iter().enumerate() {
                for e in 0..5 {
                    let (i, k) = match *gr {
                        Group::Diag(d) => (e as isize, e as isize + d),
                        Group::Col(n) => (e as isize, n as isize),
                        _ => unreachable!("one-axis groups only"),
                    };
                    let naive: C = if (0..5).contains(&k) {
                        (0..g.len)
                            .filter(|&j| (j / s) % 5 == i as usize)
                            .map(|j| {
                                gout[j].conj() * inp[(j as isize + (k - i) * s as isize) as usize]
                            })
                            .sum()
                    } else {
                        C::new(0.0, 0.0)
                    };
                    assert!(
                        (fast[gi * 5 + e] - naive).norm() < 1e-12,
                        "group {gr:?} pair {e}"
                    );
                }
            }
            let (mut wa, mut wb) = (vec![C::new(0.0, 0.0); 25], vec![C::new(0.0, 0.0); 25]);
            dense_weights_banded(&g, s, 2, &gout, &inp, &mut wa);
            dense_weights_banded_impl(&g, s, 2, &gout, &inp, &mut wb, false);
            assert_eq!(bits(&wa), bits(&wb));
            let (mut a, mut b) = (vec![C::new(0.0, 0.0); g.len], vec![C::new(0.0, 0.0); g.len]);
            dense_apply_banded(&g, s, 1, &m, &inp, &mut a);
            dense_apply_banded_impl(&g, s, 1, &m, &inp, &mut b);
            assert_eq!(bits(&a), bits(&b));
            // Phase passes (odd run lengths included: c = 5).
            for conj in [false, true] {
                diag_apply(&g, s, &m[..5], conj, &inp, &mut a);
                diag_apply_impl(&g, s, &m[..5], conj, &inp, &mut b, false);
                assert_eq!(bits(&a), bits(&b), "diag_apply s={s} conj={conj}");
            }
            a.copy_from_slice(&inp);
            b.copy_from_slice(&inp);
            diag_scale(&g, s, &m[..5], &mut a);
            diag_scale_impl(&g, s, &m[..5], &mut b, false);
            assert_eq!(bits(&a), bits(&b), "diag_scale s={s}");
        }
    }
}
