//! Sector kernels: two-axis maps that conserve `n_a + n_b` (beamsplitters) or `n_a - n_b`
//! (two-mode squeezing, loss superoperators), applied block by block with complex or real
//! blocks, their adjoints and the block weights of their derivatives.

use super::layout::{SectorOffsets, SectorTable};
use crate::sim::simd::{as_f64, as_f64_mut, axpy, axpy_conj, dispatch};
use num_complex::Complex64 as C;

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
pub(super) fn sector_apply_transposed_impl(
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

/// Block weights `W[row][col] = sum conj(gout[row]) psi[col]` in the layout of the data
/// (`psi`'s block gathered into `scratch`, at least `c` long).
#[inline(always)]
pub(super) fn sector_weights_impl(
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
pub(super) fn sector_apply_real_body(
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

dispatch!(
    /// `out = T inp` for a sector map given its transposed blocks (see [`sector_transpose`]).
    sector_apply_transposed => sector_apply_transposed_impl(table: &SectorTable, offs: &SectorOffsets, data_t: &[C], conj: bool, inp: &[C], out: &mut [C], scratch: &mut [C]));
dispatch!(
    /// Block weights `W[row][col] = sum conj(gout[row]) psi[col]` in the layout of the data.
    sector_weights => sector_weights_impl(table: &SectorTable, offs: &SectorOffsets, gout: &[C], psi: &[C], w: &mut [C], scratch: &mut [C]));
dispatch!(simd
    /// `out = B inp` (`adjoint`: `B^T inp`, the adjoint of a real map, and the conjugate maps
    /// are the same) for a sector map with real blocks, `pre` from [`sector_real_prepare`]: per
    /// block the input gathered into real and imaginary parts, eight rows at a time accumulated
    /// in registers over the real columns (two fused multiply-adds per entry, half the complex
    /// form's). `scratch`: at least `c`.
    sector_apply_real => sector_apply_real_body(table: &SectorTable, offs: &SectorOffsets, pre: &[C], adjoint: bool, inp: &[C], out: &mut [C], scratch: &mut [C]));
