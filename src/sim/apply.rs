//! Applying gate matrices to state tensors, their adjoints, and the contractions that give
//! parameter gradients. Works on raw tensors of `axes` axes of size `cutoff` (row-major,
//! axis 0 slowest): a [`Ket`](super::Ket) is `modes` axes, a
//! [`DensityMatrix`](super::DensityMatrix) is `2 * modes` axes.
//!
//! Nothing allocates once a [`Workspace`] has grown to the largest size used.
//!
//! Gradient convention (reverse pass): for a real loss L of a state psi, `g = dL/dpsi^*` so that
//! `dL = 2 Re <g, dpsi>`. Through `psi_out = U psi_in`: `g_in = U^H g_out` (apply with
//! [`Which::Adjoint`]) and `dL/dt = 2 Re <g_out, (dU/dt) psi_in>`; the `contract_*` functions
//! return `C = sum conj(g_out) (x) psi_in` so that `Re <g_out, dU psi_in> = re_dot(dU, C)`.

use super::gates::{SectorTable, ZERO};
use super::kernel::{gemm_j, gemm_jfree, swap_j};
use num_complex::Complex64 as C;

/// Which operator to apply, given a stored U.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// U.
    U,
    /// U^H (conjugate transpose) — the reverse pass.
    Adjoint,
    /// conj(U) (no transpose) — the right factor of `U rho U^H` on a density matrix's
    /// column axes.
    Conj,
}

/// Reusable scratch space for the `apply_*` functions.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    buf: Vec<C>,
    mat: Vec<C>,
    v: Vec<C>,
    w: Vec<C>,
    bases: Vec<usize>,
}

impl Workspace {
    pub fn new() -> Self {
        Self::default()
    }
}

fn grow(v: &mut Vec<C>, n: usize) {
    if v.len() < n {
        v.resize(n, ZERO);
    }
}

#[inline]
fn stride(axes: usize, cutoff: usize, axis: usize) -> usize {
    cutoff.pow((axes - 1 - axis) as u32)
}

/// Write the effective matrix (U, U^H or conj U) of the row-major `c x c` matrix `u`.
fn effective(u: &[C], c: usize, which: Which, out: &mut [C]) {
    match which {
        Which::U => out[..c * c].copy_from_slice(u),
        Which::Conj => {
            for (o, x) in out.iter_mut().zip(u) {
                *o = x.conj();
            }
        }
        Which::Adjoint => {
            for m in 0..c {
                for n in 0..c {
                    out[m * c + n] = u[n * c + m].conj();
                }
            }
        }
    }
}

/// Apply the one-mode dense `cutoff x cutoff` matrix `u` (row-major) along `axis`.
pub fn apply_1mode(
    data: &mut [C],
    axes: usize,
    cutoff: usize,
    axis: usize,
    u: &[C],
    which: Which,
    ws: &mut Workspace,
) {
    let c = cutoff;
    assert_eq!(u.len(), c * c);
    assert!(axis < axes);
    let s = stride(axes, c, axis);
    let block = c * s;
    assert_eq!(data.len() % block, 0);
    grow(&mut ws.mat, c * c);
    effective(u, c, which, &mut ws.mat);
    if s == 1 {
        // Contiguous fibers: the tensor is an (R x c) matrix X and the result X E^T.
        grow(&mut ws.v, c * c);
        for m in 0..c {
            for n in 0..c {
                ws.v[n * c + m] = ws.mat[m * c + n];
            }
        }
        let rows = data.len() / c;
        grow(&mut ws.w, c * c);
        swap_j(&ws.v[..c * c], &mut ws.w[..c * c]);
        grow(&mut ws.buf, data.len());
        let tmp = &mut ws.buf[..data.len()];
        gemm_j(data, &ws.v[..c * c], &ws.w[..c * c], tmp, rows, c, c);
        data.copy_from_slice(tmp);
        return;
    }
    // Strided fibers: per block, out (c x s) = E (c x c) * in (c x s).
    // (`J in` formed in the kernel's registers.)
    let mat = &ws.mat[..c * c];
    grow(&mut ws.buf, block);
    let tmp = &mut ws.buf[..block];
    for chunk in data.chunks_exact_mut(block) {
        gemm_jfree(mat, chunk, tmp, c, c, s);
        chunk.copy_from_slice(tmp);
    }
}

/// Multiply elementwise along `axis` by the diagonal `d` (U = diag(d)); `Adjoint` and `Conj`
/// both multiply by conj(d).
pub fn apply_diag(data: &mut [C], axes: usize, cutoff: usize, axis: usize, d: &[C], which: Which) {
    let c = cutoff;
    assert_eq!(d.len(), c);
    let s = stride(axes, c, axis);
    let block = c * s;
    let conj = which != Which::U;
    for chunk in data.chunks_exact_mut(block) {
        for (n, row) in chunk.chunks_exact_mut(s).enumerate() {
            let f = if conj { d[n].conj() } else { d[n] };
            for x in row {
                *x *= f;
            }
        }
    }
}

/// All tensor offsets whose digits on axes `a` and `b` are 0.
fn fill_bases(bases: &mut Vec<usize>, axes: usize, cutoff: usize, a: usize, b: usize) {
    bases.clear();
    bases.push(0);
    for ax in 0..axes {
        if ax == a || ax == b {
            continue;
        }
        let st = stride(axes, cutoff, ax);
        let len = bases.len();
        for k in 1..cutoff {
            for i in 0..len {
                let v = bases[i] + k * st;
                bases.push(v);
            }
        }
    }
}

/// Apply a two-mode gate given as sector data `m` over `table`, acting on axes `a` (the gate's
/// first mode) and `b` (second mode); `a != b`, either order.
#[allow(clippy::too_many_arguments)]
pub fn apply_2mode(
    data: &mut [C],
    axes: usize,
    cutoff: usize,
    a: usize,
    b: usize,
    table: &SectorTable,
    m: &[C],
    which: Which,
    ws: &mut Workspace,
) {
    let c = cutoff;
    assert!(a != b && a < axes && b < axes);
    assert_eq!(table.cutoff, c);
    assert_eq!(m.len(), table.total);
    let sa = stride(axes, c, a);
    let sb = stride(axes, c, b);
    fill_bases(&mut ws.bases, axes, c, a, b);
    grow(&mut ws.v, c);
    grow(&mut ws.w, c);
    let v = &mut ws.v[..c];
    let w = &mut ws.w[..c];
    for &base in &ws.bases {
        for sec in &table.sectors {
            let len = sec.len;
            if len == 1 {
                let (n0, n1) = sec.state(0);
                let k = base + n0 * sa + n1 * sb;
                let z = m[sec.start];
                data[k] *= if which == Which::U { z } else { z.conj() };
                continue;
            }
            let off = |i: usize| {
                let (n0, n1) = sec.state(i);
                base + n0 * sa + n1 * sb
            };
            for (i, vi) in v[..len].iter_mut().enumerate() {
                *vi = data[off(i)];
            }
            let blk = &m[sec.start..sec.start + len * len];
            block_mv(which, len, blk, &v[..len], &mut w[..len]);
            for (i, wi) in w[..len].iter().enumerate() {
                data[off(i)] = *wi;
            }
        }
    }
}

#[inline]
fn block_mv(which: Which, len: usize, blk: &[C], v: &[C], out: &mut [C]) {
    match which {
        Which::U => {
            for (i, o) in out.iter_mut().enumerate() {
                let row = &blk[i * len..(i + 1) * len];
                let mut acc = ZERO;
                for (x, y) in row.iter().zip(v) {
                    acc += x * y;
                }
                *o = acc;
            }
        }
        Which::Conj => {
            for (i, o) in out.iter_mut().enumerate() {
                let row = &blk[i * len..(i + 1) * len];
                let mut acc = ZERO;
                for (x, y) in row.iter().zip(v) {
                    acc += x.conj() * y;
                }
                *o = acc;
            }
        }
        Which::Adjoint => {
            out.fill(ZERO);
            for (j, vj) in v.iter().enumerate() {
                let row = &blk[j * len..(j + 1) * len];
                for (o, x) in out.iter_mut().zip(row) {
                    *o += x.conj() * vj;
                }
            }
        }
    }
}

/// `Re sum_k conj(a_k) ... `: `Re sum_k d_k * c_k` — pairs a derivative matrix (any layout)
/// with the contraction of the same layout.
pub fn re_dot(d: &[C], c: &[C]) -> f64 {
    assert_eq!(d.len(), c.len());
    d.iter().zip(c).map(|(x, y)| (x * y).re).sum()
}

/// `out[m * c + n] = sum over fibers along axis of conj(g[.., m, ..]) psi[.., n, ..]`, so that
/// `Re <g, (dU on axis) psi> = re_dot(dU, out)` for a dense dU.
pub fn contract_1mode(g: &[C], psi: &[C], axes: usize, cutoff: usize, axis: usize, out: &mut [C]) {
    let c = cutoff;
    assert_eq!(out.len(), c * c);
    assert_eq!(g.len(), psi.len());
    let s = stride(axes, c, axis);
    let block = c * s;
    out.fill(ZERO);
    for (gc, pc) in g.chunks_exact(block).zip(psi.chunks_exact(block)) {
        for m in 0..c {
            let grow_ = &gc[m * s..(m + 1) * s];
            for n in 0..c {
                let prow = &pc[n * s..(n + 1) * s];
                let mut acc = ZERO;
                for (x, y) in grow_.iter().zip(prow) {
                    acc += x.conj() * y;
                }
                out[m * c + n] += acc;
            }
        }
    }
}

/// Diagonal of [`contract_1mode`]: `out[n] = sum conj(g[.., n, ..]) psi[.., n, ..]`, so that
/// `Re <g, diag(dd) psi> = re_dot(dd, out)`.
pub fn contract_diag(g: &[C], psi: &[C], axes: usize, cutoff: usize, axis: usize, out: &mut [C]) {
    let c = cutoff;
    assert_eq!(out.len(), c);
    let s = stride(axes, c, axis);
    let block = c * s;
    out.fill(ZERO);
    for (gc, pc) in g.chunks_exact(block).zip(psi.chunks_exact(block)) {
        for n in 0..c {
            let mut acc = ZERO;
            for (x, y) in gc[n * s..(n + 1) * s].iter().zip(&pc[n * s..(n + 1) * s]) {
                acc += x.conj() * y;
            }
            out[n] += acc;
        }
    }
}

/// Sector-structured contraction: `out` (layout of `table`) holds
/// `sum over bases of conj(g[row state]) psi[column state]` per sector block, so that
/// `Re <g, dU psi> = re_dot(dU, out)` for dU in sector data.
#[allow(clippy::too_many_arguments)]
pub fn contract_2mode(
    g: &[C],
    psi: &[C],
    axes: usize,
    cutoff: usize,
    a: usize,
    b: usize,
    table: &SectorTable,
    out: &mut [C],
    ws: &mut Workspace,
) {
    let c = cutoff;
    assert_eq!(out.len(), table.total);
    let sa = stride(axes, c, a);
    let sb = stride(axes, c, b);
    fill_bases(&mut ws.bases, axes, c, a, b);
    grow(&mut ws.v, c);
    grow(&mut ws.w, c);
    out.fill(ZERO);
    for &base in &ws.bases {
        for sec in &table.sectors {
            let len = sec.len;
            for i in 0..len {
                let (n0, n1) = sec.state(i);
                let k = base + n0 * sa + n1 * sb;
                ws.v[i] = g[k].conj();
                ws.w[i] = psi[k];
            }
            let blk = &mut out[sec.start..sec.start + len * len];
            for i in 0..len {
                let gi = ws.v[i];
                for j in 0..len {
                    blk[i * len + j] += gi * ws.w[j];
                }
            }
        }
    }
}
