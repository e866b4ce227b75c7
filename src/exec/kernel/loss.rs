//! The pure-loss channel on a density matrix as a triangular map: `LossChannel`'s Kraus
//! operators only lower photon numbers, so its superoperator reads each output entry from
//! the entries `l` photons above it, `rho'[m][n] = sum_l A_l(m, n) rho[m + l][n + l]`.
//!
//! With `K_l = sum_k sqrt(C(k, l)) sqrt(T)^(k-l) sqrt(1-T)^l |k-l><k|` (SF's `lossChannel`),
//! `rho' = sum_l K_l rho K_l^H` gives `A_l(m, n) = <m|K_l|m+l> <n|K_l|n+l>`: one term per
//! `(m, n, l)` with `m + l, n + l < c`, about `c^3 / 3` of them against the `2 c^3 / 3`
//! entries of the superoperator's difference-sector blocks (half of each block is zero). The
//! coefficients are read from those blocks (the gate's own matrix data), so both paths use
//! the same numbers; the ket axis `a` (stride `sa`) and the bra axis `b` (stride `sb < sa`)
//! are those of one mode. All coefficients are real.

use super::layout::SectorTable;
use crate::sim::simd::{as_f64, as_f64_mut, dispatch};
use num_complex::Complex64 as C;

/// Length (complex slots) of [`loss_prepare`]'s output at cutoff `c`: `c^3` (each real
/// coefficient stored twice, once per lane of a complex number).
pub fn loss_prepared_len(c: usize) -> usize {
    c * c * c
}

/// The coefficients `A_l(m, n) = S[(m, n), (m + l, n + l)]` of a loss superoperator `s` (laid
/// out as in the difference table `table`), at f64 offsets `2 ((l c + m) c + n)` and the one
/// after it (the same value twice, so a run over `n` multiplies interleaved complex numbers
/// lane by lane); zero where `n + l >= c`. In the block of `D = m - n` the pairs are listed
/// by increasing `m`, from `(max(D, 0), max(-D, 0))`: `(m, n)` is row `min(m, n)` and
/// `(m + l, n + l)` column `min(m, n) + l`.
pub fn loss_prepare(table: &SectorTable, s: &[C], out: &mut [C]) {
    let c = table.c;
    let o = as_f64_mut(&mut out[..loss_prepared_len(c)]);
    o.fill(0.0);
    for l in 0..c {
        for m in 0..c - l {
            for n in 0..c - l {
                let key = (m + c - 1) - n;
                let (_, size, doff) = table.blocks[key];
                let row = m.min(n);
                let v = s[doff + row * size + row + l].re;
                let at = 2 * ((l * c + m) * c + n);
                o[at] = v;
                o[at + 1] = v;
            }
        }
    }
}

/// `out = L inp` (`adjoint`: `L^T inp`, the same real map transposed) for the loss map with
/// prepared coefficients `coef` ([`loss_prepare`]) on axes of strides `sa > sb`. The flat
/// index is `((o c + m) (sa / (c sb)) + mid) c sb + n sb + i`, so for fixed `(o, mid)` the
/// entries of ket digit `m` form one contiguous row over `(n, i)`; each `(m, l)` is one pass
/// of real-by-complex multiply-adds between row `m` (from digit `n = 0`) and row `m + l` (from
/// digit `n = l`), `c - l` digits long. Forward: row `m` gathers; adjoint: row `m + l`
/// receives. Sums run over `l` in increasing order, the same in every build.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn loss_apply_impl(
    c: usize,
    sa: usize,
    sb: usize,
    coef: &[C],
    adjoint: bool,
    inp: &[C],
    out: &mut [C],
) {
    let len = inp.len().min(out.len());
    let (x, y) = (as_f64(&inp[..len]), as_f64_mut(&mut out[..len]));
    let coef = as_f64(&coef[..loss_prepared_len(c)]);
    y.fill(0.0);
    let mids = sa / (c * sb);
    for o in 0..len / (c * sa) {
        for mid in 0..mids {
            let base = o * c * sa + mid * c * sb;
            for m in 0..c {
                for l in 0..c - m {
                    let (lo, hi) = (base + m * sa, base + (m + l) * sa + l * sb);
                    let (d, s) = if adjoint { (hi, lo) } else { (lo, hi) };
                    let run = 2 * (c - l) * sb;
                    let cr = &coef[2 * (l * c + m) * c..2 * (l * c + m) * c + 2 * (c - l)];
                    let (ys, xs) = (&mut y[2 * d..2 * d + run], &x[2 * s..2 * s + run]);
                    if sb == 1 {
                        for ((yv, xv), a) in ys.iter_mut().zip(xs).zip(cr) {
                            *yv += a * xv;
                        }
                    } else {
                        let w = 2 * sb;
                        for ((yr, xr), a) in ys
                            .chunks_exact_mut(w)
                            .zip(xs.chunks_exact(w))
                            .zip(cr.iter().step_by(2))
                        {
                            for (yv, xv) in yr.iter_mut().zip(xr) {
                                *yv += a * xv;
                            }
                        }
                    }
                }
            }
        }
    }
}

dispatch!(
    /// `out = L inp` (`adjoint`: `L^T inp`) for the loss map on axes of strides `sa > sb`.
    loss_apply => loss_apply_impl(c: usize, sa: usize, sb: usize, coef: &[C], adjoint: bool, inp: &[C], out: &mut [C]));
