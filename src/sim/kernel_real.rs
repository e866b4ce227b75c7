//! Complex GEMMs with one real factor, for gates whose matrix is real once its phases are
//! split off (`D(r, 0)`, `S(r, 0)`, see `sim::gates::def::GateDef::real_phase`): half the fused
//! multiply-adds of [`super::kernel`]'s complex product, because a real entry times a complex
//! number is two real products, not four.
//!
//! Both forms accumulate one chain per output lane, from 0, over `p = 0..k` in order:
//! - [`gemm_ra`], `OUT = A B` with `A` real (the matrix, off the last axis): lane `j` of row
//!   `i` is `s = fma(A[i][p], B[p][j], s)`;
//! - [`gemm_rb`], `OUT = A B` with `B` real (the matrix, on the last axis), given as `B` with
//!   every entry twice (`bdup[p][2q] = bdup[p][2q + 1] = B[p][q]`): lane `j` of row `i` is
//!   `s = fma(A[i][p].re or .im, bdup[p][j], s)` (re on even lanes, im on odd).
//!
//! Rows go in tiles of two (`tile_rows`), so two accumulator sets share each load of `B`
//! and hide the FMA latency. [`gemm_ra`] skips a `p` where every row of its tile has
//! `A[i][p] = 0` (the rows `i, i + 2` of a squeezing matrix share its checkerboard zeros).
//! The AVX2 and AVX-512 builds tile the lanes differently but the rows the same, so every
//! build does the same fused multiply-adds in the same order per lane: results do not depend
//! on the CPU.

use super::simd::{as_f64, as_f64_mut, by_gemm_level};
use num_complex::Complex64 as C;

/// The row tiles of an `m`-row product: pairs `(4q, 4q + 2)`, `(4q + 1, 4q + 3)`, then the
/// remaining rows alone (`None` second row).
fn tile_rows(m: usize) -> impl Iterator<Item = (usize, Option<usize>)> {
    let full = m / 4 * 4;
    (0..full)
        .filter_map(|i| {
            let base = i / 4 * 4;
            let t = i % 4;
            (t < 2).then_some((base + t, Some(base + t + 2)))
        })
        .chain((full..m).map(|i| (i, None)))
}

/// The coefficient of lane `j` for row `i`, column `p`: `A[i][p]` (real `A` read with `step`
/// between entries), or the real / imaginary part of complex `A[i][p]` (`PAIR`).
#[inline(always)]
fn coef<const PAIR: bool>(a: &[f64], idx: usize, j: usize) -> f64 {
    if PAIR {
        a[2 * idx + (j & 1)]
    } else {
        a[idx]
    }
}

/// The reference body, scalar: rows by `tile_rows`, lanes `j0..len` of each, the skip rule
/// of [`gemm_ra`] (never for `PAIR`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scalar_rows<const PAIR: bool>(
    a: &[f64],
    step: usize,
    b: &[f64],
    out: &mut [f64],
    (r0, r1): (usize, Option<usize>),
    k: usize,
    len: usize,
    j0: usize,
) {
    for r in std::iter::once(r0).chain(r1) {
        for j in j0..len {
            let mut s = 0.0f64;
            for p in 0..k {
                if !PAIR && skip(a, step, (r0, r1), k, p) {
                    continue;
                }
                let x = coef::<PAIR>(a, (r * k + p) * if PAIR { 1 } else { step }, j);
                s = x.mul_add(b[p * len + j], s);
            }
            out[r * len + j] = s;
        }
    }
}

/// [`gemm_ra`]'s skip rule: every row of the tile has a zero at column `p`.
#[inline(always)]
fn skip(a: &[f64], step: usize, (r0, r1): (usize, Option<usize>), k: usize, p: usize) -> bool {
    a[(r0 * k + p) * step] == 0.0 && r1.is_none_or(|r| a[(r * k + p) * step] == 0.0)
}

#[allow(clippy::too_many_arguments)]
fn body_portable<const PAIR: bool>(
    a: &[f64],
    step: usize,
    b: &[f64],
    out: &mut [f64],
    m: usize,
    k: usize,
    len: usize,
) {
    for rows in tile_rows(m) {
        scalar_rows::<PAIR>(a, step, b, out, rows, k, len, 0);
    }
}

/// A SIMD build of [`body_portable`]: `$tile::<V, PAIR, TWO>` computes lanes `j..j + W V`
/// of a row tile (two rows when `TWO`) with `V` accumulators per row in registers for the
/// whole `p` loop; `$row` covers a row tile with lane tiles of `4W`, `2W`, `W`; `$body` adds
/// an optional narrower build (`$small`, 4 lanes) and the scalar tail.
macro_rules! real_body {
    ($(#[$doc:meta])* $body:ident, $row:ident, $tile:ident, $feat:literal, $w:literal,
     $zero:ident, $set1:ident, $load:ident, $fmadd:ident, $store:ident, $pair:expr
     $(, small = $small:ident)?) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        #[inline]
        #[allow(clippy::too_many_arguments)]
        fn $tile<const V: usize, const PAIR: bool, const TWO: bool>(
            a: &[f64],
            step: usize,
            b: &[f64],
            out: &mut [f64],
            (r0, r1): (usize, usize),
            k: usize,
            len: usize,
            j: usize,
        ) {
            use std::arch::x86_64::*;
            let stride = if PAIR { 2 } else { step };
            assert!(
                k > 0
                    && j + $w * V <= len
                    && b.len() >= k * len
                    && out.len() >= (r0.max(r1) + 1) * len
                    && a.len() >= ((r0.max(r1) * k + k - 1) * stride + 1) + usize::from(PAIR)
            );
            let mut s0 = [$zero(); V];
            let mut s1 = [$zero(); V];
            // SAFETY (all pointer reads below): row r's entries (r k + p) stride (+ 1) lie in
            // `a`, and b's lanes p len + j .. p len + j + W V in `b` (asserted above).
            let (pa0, pa1) = unsafe { (a.as_ptr().add(r0 * k * stride), a.as_ptr().add(r1 * k * stride)) };
            let mut pb = unsafe { b.as_ptr().add(j) };
            for p in 0..k {
                let (x0, x1) = unsafe {
                    let (q0, q1) = (pa0.add(p * stride), pa1.add(p * stride));
                    if PAIR {
                        ($pair(q0), $pair(q1))
                    } else {
                        if *q0 == 0.0 && (!TWO || *q1 == 0.0) {
                            pb = pb.add(len);
                            continue;
                        }
                        ($set1(*q0), $set1(*q1))
                    }
                };
                for v in 0..V {
                    let y = unsafe { $load(pb.add($w * v)) };
                    s0[v] = $fmadd(x0, y, s0[v]);
                    if TWO {
                        s1[v] = $fmadd(x1, y, s1[v]);
                    }
                }
                pb = unsafe { pb.add(len) };
            }
            for v in 0..V {
                // SAFETY: r len + j + W v + W - 1 < (r + 1) len <= out.len() (asserted).
                unsafe {
                    $store(out.as_mut_ptr().add(r0 * len + j + $w * v), s0[v]);
                    if TWO {
                        $store(out.as_mut_ptr().add(r1 * len + j + $w * v), s1[v]);
                    }
                }
            }
        }

        /// One row tile of `$body`: lane tiles of `4W`, `2W`, `W`, the narrower build, the
        /// scalar tail.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        #[inline]
        #[allow(clippy::too_many_arguments)]
        fn $row<const PAIR: bool, const TWO: bool>(
            a: &[f64],
            step: usize,
            b: &[f64],
            out: &mut [f64],
            rows: (usize, usize),
            k: usize,
            len: usize,
        ) -> usize {
            let mut j = 0;
            while j + 4 * $w <= len {
                $tile::<4, PAIR, TWO>(a, step, b, out, rows, k, len, j);
                j += 4 * $w;
            }
            if j + 2 * $w <= len {
                $tile::<2, PAIR, TWO>(a, step, b, out, rows, k, len, j);
                j += 2 * $w;
            }
            if j + $w <= len {
                $tile::<1, PAIR, TWO>(a, step, b, out, rows, k, len, j);
                j += $w;
            }
            j
        }

        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        fn $body<const PAIR: bool>(
            a: &[f64],
            step: usize,
            b: &[f64],
            out: &mut [f64],
            m: usize,
            k: usize,
            len: usize,
        ) {
            for rows in tile_rows(m) {
                // The lane tiles, then (AVX-512) AVX2's 4-lane tile and the scalar tail.
                #[allow(unused_mut)]
                let mut j = match rows {
                    (r0, Some(r1)) => $row::<PAIR, true>(a, step, b, out, (r0, r1), k, len),
                    (r0, None) => $row::<PAIR, false>(a, step, b, out, (r0, r0), k, len),
                };
                $(
                    if j + 4 <= len {
                        match rows {
                            (r0, Some(r1)) => {
                                $small::<1, PAIR, true>(a, step, b, out, (r0, r1), k, len, j)
                            }
                            (r0, None) => {
                                $small::<1, PAIR, false>(a, step, b, out, (r0, r0), k, len, j)
                            }
                        }
                        j += 4;
                    }
                )?
                scalar_rows::<PAIR>(a, step, b, out, rows, k, len, j);
            }
        }
    };
}

/// `(re, im)` at `p` repeated over an AVX2 vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn pair_avx2(p: *const f64) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    // SAFETY: the caller passes two readable f64.
    unsafe { _mm256_broadcast_pd(&*(p as *const __m128d)) }
}

/// `(re, im)` at `p` repeated over an AVX-512 vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn pair_avx512(p: *const f64) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    // SAFETY: the caller passes two readable f64 (loaded unaligned).
    unsafe { _mm512_castps_pd(_mm512_broadcast_f32x4(_mm_castpd_ps(_mm_loadu_pd(p)))) }
}

real_body!(
    /// [`body_portable`] on AVX2 + FMA: lane tiles of 16, 8 and 4, then the scalar tail.
    body_avx2, row_avx2, tile_avx2, "avx2,fma", 4,
    _mm256_setzero_pd, _mm256_set1_pd, _mm256_loadu_pd, _mm256_fmadd_pd, _mm256_storeu_pd,
    pair_avx2);
real_body!(
    /// [`body_portable`] on AVX-512: lane tiles of 32, 16 and 8, AVX2's 4-lane tile, then the
    /// scalar tail.
    body_avx512, row_avx512, tile_avx512, "avx512f,avx2,fma", 8,
    _mm512_setzero_pd, _mm512_set1_pd, _mm512_loadu_pd, _mm512_fmadd_pd, _mm512_storeu_pd,
    pair_avx512, small = tile_avx2);

/// The body of this CPU's build.
#[allow(clippy::too_many_arguments)]
fn body<const PAIR: bool>(
    a: &[f64],
    step: usize,
    b: &[f64],
    o: &mut [f64],
    m: usize,
    k: usize,
    len: usize,
) {
    by_gemm_level!(
        body_avx512::<PAIR>(a, step, b, o, m, k, len),
        body_avx2::<PAIR>(a, step, b, o, m, k, len),
        body_portable::<PAIR>(a, step, b, o, m, k, len)
    )
}

/// `out (m x n) = A (m x k) b (k x n)`, `b` and `out` complex row-major, `A` real: entry
/// `A[i][p]` is `a[(i k + p) step]` (`step = 2` reads the real parts of a complex matrix as
/// it is stored). See the module docs for the order of operations.
pub fn gemm_ra(a: &[f64], step: usize, b: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    assert!(step >= 1 && (m * k == 0 || a.len() > (m * k - 1) * step));
    assert!(b.len() >= k * n && out.len() >= m * n);
    let o = as_f64_mut(&mut out[..m * n]);
    body::<false>(a, step, as_f64(&b[..k * n]), o, m, k, 2 * n)
}

/// `out (m x n) = a (m x k) B (k x n)`, `a` and `out` complex row-major, `B` real given as
/// `bdup` (`k x 2n`, every entry twice: `exec::kernel::real_layout` on the last axis).
pub fn gemm_rb(a: &[C], bdup: &[f64], out: &mut [C], m: usize, k: usize, n: usize) {
    assert!(a.len() >= m * k && bdup.len() >= 2 * k * n && out.len() >= m * n);
    let o = as_f64_mut(&mut out[..m * n]);
    body::<true>(as_f64(&a[..m * k]), 1, &bdup[..2 * k * n], o, m, k, 2 * n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    fn real_matrix(m: usize, k: usize, checker: bool) -> Vec<f64> {
        (0..m * k)
            .map(|i| {
                let (r, p) = (i / k, i % k);
                if checker && (r + p) % 2 == 1 {
                    0.0
                } else {
                    (i as f64 * 0.37).sin()
                }
            })
            .collect()
    }

    fn complex(n: usize, s: f64) -> Vec<C> {
        (0..n)
            .map(|i| C::new((i as f64 * 0.11 + s).cos(), (i as f64 * 0.7 - s).sin()))
            .collect()
    }

    /// Both forms equal the complex product with a real factor, and every build (portable,
    /// AVX2, AVX-512, dispatched) gives the same bits, tails and skipped zeros included.
    #[test]
    fn real_gemms_match_the_complex_product_and_agree_across_builds() {
        for (m, k, n) in [
            (16, 16, 16),
            (3, 5, 7),
            (6, 16, 29),
            (1, 4, 1),
            (5, 3, 40),
            (9, 7, 23),
        ] {
            for checker in [false, true] {
                let ar = real_matrix(m, k, checker);
                // As complex data with zero imaginary parts (step 2).
                let ac: Vec<C> = ar.iter().map(|&x| C::new(x, 0.0)).collect();
                let b = complex(k * n, 0.3);
                let mut out = vec![C::default(); m * n];
                gemm_ra(as_f64(&ac), 2, &b, &mut out, m, k, n);
                let mut out1 = vec![C::default(); m * n];
                gemm_ra(&ar, 1, &b, &mut out1, m, k, n);
                assert_eq!(bits(as_f64(&out)), bits(as_f64(&out1)), "step {m}x{k}x{n}");
                for i in 0..m {
                    for j in 0..n {
                        let want: C = (0..k).map(|p| ar[i * k + p] * b[p * n + j]).sum();
                        assert!((out[i * n + j] - want).norm() < 1e-13);
                    }
                }
                let mut slow = vec![0.0; 2 * m * n];
                body_portable::<false>(&ar, 1, as_f64(&b), &mut slow, m, k, 2 * n);
                assert_eq!(bits(as_f64(&out1)), bits(&slow), "ra portable {m}x{k}x{n}");

                // gemm_rb: a complex (m x k) times real B (k x n) = A'^T for A' (n x k).
                let bt = real_matrix(n, k, checker);
                let mut bdup = vec![0.0; 2 * k * n];
                for p in 0..k {
                    for q in 0..n {
                        bdup[p * 2 * n + 2 * q] = bt[q * k + p];
                        bdup[p * 2 * n + 2 * q + 1] = bt[q * k + p];
                    }
                }
                let a = complex(m * k, 1.1);
                let mut o = vec![C::default(); m * n];
                gemm_rb(&a, &bdup, &mut o, m, k, n);
                for i in 0..m {
                    for q in 0..n {
                        let want: C = (0..k).map(|p| a[i * k + p] * bt[q * k + p]).sum();
                        assert!((o[i * n + q] - want).norm() < 1e-13);
                    }
                }
                let mut slow_b = vec![0.0; 2 * m * n];
                body_portable::<true>(as_f64(&a), 1, &bdup, &mut slow_b, m, k, 2 * n);
                assert_eq!(bits(as_f64(&o)), bits(&slow_b), "rb portable {m}x{k}x{n}");

                #[cfg(target_arch = "x86_64")]
                {
                    use std::arch::is_x86_feature_detected as det;
                    let mut x = vec![0.0; 2 * m * n];
                    if det!("avx2") && det!("fma") {
                        // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                        unsafe { body_avx2::<false>(&ar, 1, as_f64(&b), &mut x, m, k, 2 * n) };
                        assert_eq!(bits(&x), bits(&slow), "ra avx2 {m}x{k}x{n}");
                        unsafe { body_avx2::<true>(as_f64(&a), 1, &bdup, &mut x, m, k, 2 * n) };
                        assert_eq!(bits(&x), bits(&slow_b), "rb avx2 {m}x{k}x{n}");
                    }
                    if det!("avx512f") && det!("avx2") && det!("fma") {
                        // SAFETY: the CPU supports AVX-512F, AVX2 and FMA (checked above).
                        unsafe { body_avx512::<false>(&ar, 1, as_f64(&b), &mut x, m, k, 2 * n) };
                        assert_eq!(bits(&x), bits(&slow), "ra avx512 {m}x{k}x{n}");
                        unsafe { body_avx512::<true>(as_f64(&a), 1, &bdup, &mut x, m, k, 2 * n) };
                        assert_eq!(bits(&x), bits(&slow_b), "rb avx512 {m}x{k}x{n}");
                    }
                }
            }
        }
    }
}
