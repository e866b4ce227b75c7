//! The hot inner kernel of dense one-mode gates. A complex product is done as two real
//! axpy streams on interleaved (re, im) rows — `(ar + i ai) y = ar y + ai (J y)` with
//! `J (yr, yi) = (-yi, yr)` — so the inner loop is pure real fused multiply-adds, on a `J b`
//! copy made beforehand ([`gemm_j`], for matrices prepared once) or on a lane swap of `b` in
//! registers ([`gemm_jfree`], for the state). An AVX2+FMA build with the output tile in
//! registers is dispatched at run time
//! (the default x86-64 target has only SSE2); the portable build does the same fused
//! multiply-adds in the same order, so the simulator's and the executor's results are
//! bit-identical on every CPU.

use super::simd::{as_f64, as_f64_mut, by_gemm_level};
use num_complex::Complex64 as C;

/// `dst = J src` on interleaved data: (re, im) -> (-im, re).
pub fn swap_j(src: &[C], dst: &mut [C]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = C::new(-s.im, s.re);
    }
}

/// One output element's sum, the reference order every path follows: two running sums from
/// 0, over `p = 0..k` with `a[i][p] != 0`, `s1 = fma(ar, y1[p], s1)` and
/// `s2 = fma(ai, y2[p], s2)`, then `o = s1 + s2`. Two independent chains keep the FMA units
/// busy; `mul_add` is correctly rounded everywhere (a hardware FMA, or libm's exact software
/// `fma` on CPUs without one), so every path below gives the same bits on every CPU.
/// With `JFREE`, `b2` is unused and `J y` is formed from `b1` itself: `y2[2q] = -y1[2q + 1]`,
/// `y2[2q + 1] = y1[2q]`, and `fma(ai, -y, s) = fma(-ai, y, s)` exactly, so both forms give
/// the same bits.
#[inline(always)]
fn body_portable<const JFREE: bool>(
    a: &[C],
    b1: &[f64],
    b2: &[f64],
    out: &mut [f64],
    m: usize,
    k: usize,
    len: usize,
) {
    for (i, orow) in out[..m * len].chunks_exact_mut(len).enumerate() {
        scalar_lanes::<JFREE>(&a[i * k..(i + 1) * k], b1, b2, orow, 0);
    }
}

/// Lanes `j..` of one output row in plain scalar code (the reference order above).
#[inline(always)]
fn scalar_lanes<const JFREE: bool>(arow: &[C], b1: &[f64], b2: &[f64], orow: &mut [f64], j: usize) {
    let len = orow.len();
    for (jj, o) in orow.iter_mut().enumerate().skip(j) {
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for (p, x) in arow.iter().enumerate() {
            if x.re == 0.0 && x.im == 0.0 {
                continue;
            }
            s1 = x.re.mul_add(b1[p * len + jj], s1);
            let y2 = if !JFREE {
                b2[p * len + jj]
            } else if jj % 2 == 0 {
                -b1[p * len + jj + 1]
            } else {
                b1[p * len + jj - 1]
            };
            s2 = x.im.mul_add(y2, s2);
        }
        *o = s1 + s2;
    }
}

/// Per-lane signs that turn `ai` into the coefficients of the swapped row in the `JFREE`
/// tiles: `(-ai, ai, -ai, ...)` against `(yi, yr, ...)`.
const JSIGNS: [f64; 8] = [-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0];

/// A SIMD build of [`body_portable`]: `$tile::<V>` computes output lanes `j..j + W V` of one
/// row (`W` lanes per vector) with `2V` accumulators held in registers for the whole `p` loop
/// (the portable body reloads and stores the row at every `p`); `$body` covers each row with
/// tiles of `4W`, `2W` and `W` lanes, then an optional narrower tile (`$small`, 4 lanes) and
/// the scalar tail. Both builds are this one text, so they cannot drift apart.
macro_rules! simd_body {
    ($(#[$doc:meta])* $body:ident, $tile:ident, $feat:literal, $w:literal,
     $zero:ident, $set1:ident, $load:ident, $fmadd:ident, $add:ident, $store:ident,
     $mul:ident, $perm:ident, $imm:literal
     $(, small = $small:ident)?) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        #[inline]
        fn $tile<const V: usize, const JFREE: bool>(
            arow: &[C],
            b1: &[f64],
            b2: &[f64],
            orow: &mut [f64],
            j: usize,
        ) {
            use std::arch::x86_64::*;
            let len = orow.len();
            assert!(
                j + $w * V <= len
                    && b1.len() >= arow.len() * len
                    && (JFREE || b2.len() >= arow.len() * len)
            );
            let mut s1 = [$zero(); V];
            let mut s2 = [$zero(); V];
            // SAFETY: JSIGNS holds 8 >= W values.
            let signs = unsafe { $load(JSIGNS.as_ptr()) };
            for (p, x) in arow.iter().enumerate() {
                if x.re == 0.0 && x.im == 0.0 {
                    continue;
                }
                let xr = $set1(x.re);
                let xi = if JFREE { $mul($set1(x.im), signs) } else { $set1(x.im) };
                let at = p * len + j;
                for v in 0..V {
                    // SAFETY: at + W v + W - 1 < (p + 1) len <= b1.len() and, unless JFREE (when
                    // b2 is not read), b2.len() (asserted).
                    unsafe {
                        let y1 = $load(b1.as_ptr().add(at + $w * v));
                        let y2 = if JFREE {
                            $perm::<$imm>(y1)
                        } else {
                            $load(b2.as_ptr().add(at + $w * v))
                        };
                        s1[v] = $fmadd(xr, y1, s1[v]);
                        s2[v] = $fmadd(xi, y2, s2[v]);
                    }
                }
            }
            for v in 0..V {
                // SAFETY: j + W v + W - 1 < len (asserted above).
                unsafe { $store(orow.as_mut_ptr().add(j + $w * v), $add(s1[v], s2[v])) };
            }
        }

        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        fn $body<const JFREE: bool>(
            a: &[C],
            b1: &[f64],
            b2: &[f64],
            out: &mut [f64],
            m: usize,
            k: usize,
            len: usize,
        ) {
            for (i, orow) in out[..m * len].chunks_exact_mut(len).enumerate() {
                let arow = &a[i * k..(i + 1) * k];
                let mut j = 0;
                while j + 4 * $w <= len {
                    $tile::<4, JFREE>(arow, b1, b2, orow, j);
                    j += 4 * $w;
                }
                if j + 2 * $w <= len {
                    $tile::<2, JFREE>(arow, b1, b2, orow, j);
                    j += 2 * $w;
                }
                if j + $w <= len {
                    $tile::<1, JFREE>(arow, b1, b2, orow, j);
                    j += $w;
                }
                $(
                    if j + 4 <= len {
                        $small::<1, JFREE>(arow, b1, b2, orow, j);
                        j += 4;
                    }
                )?
                scalar_lanes::<JFREE>(arow, b1, b2, orow, j);
            }
        }
    };
}

simd_body!(
    /// [`body_portable`] on AVX2 + FMA: tiles of 16, 8 and 4 lanes, then the scalar tail.
    body_avx2, tile_avx2, "avx2,fma", 4,
    _mm256_setzero_pd, _mm256_set1_pd, _mm256_loadu_pd, _mm256_fmadd_pd, _mm256_add_pd,
    _mm256_storeu_pd, _mm256_mul_pd, _mm256_permute_pd, 0b0101);
simd_body!(
    /// [`body_portable`] on AVX-512: tiles of 32, 16 and 8 lanes, AVX2's 4-lane tile, then
    /// the scalar tail.
    body_avx512, tile_avx512, "avx512f,avx2,fma", 8,
    _mm512_setzero_pd, _mm512_set1_pd, _mm512_loadu_pd, _mm512_fmadd_pd, _mm512_add_pd,
    _mm512_storeu_pd, _mm512_mul_pd, _mm512_permute_pd, 0x55, small = tile_avx2);

/// `out (m x n) = a (m x k) * b (k x n)`, complex row-major, given `bj = J b` (see
/// [`swap_j`]); zero entries of `a` are skipped (the checkerboard zeros of squeezing
/// matrices cost nothing). Fused multiply-adds in a fixed order (see `body_portable`):
/// the simulator and the executor share it, and its results do not depend on the CPU, so
/// seeded training reproduces everywhere.
pub fn gemm_j(a: &[C], b: &[C], bj: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    assert!(a.len() >= m * k && b.len() >= k * n && bj.len() >= k * n && out.len() >= m * n);
    let (b1, b2) = (as_f64(&b[..k * n]), as_f64(&bj[..k * n]));
    let o = as_f64_mut(&mut out[..m * n]);
    body::<false>(a, b1, b2, o, m, k, 2 * n)
}

/// [`gemm_j`] without the `J b` copy: the kernel forms `J b` from `b` in registers (a lane
/// swap), the same bits.
pub fn gemm_jfree(a: &[C], b: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    assert!(a.len() >= m * k && b.len() >= k * n && out.len() >= m * n);
    let b1 = as_f64(&b[..k * n]);
    let o = as_f64_mut(&mut out[..m * n]);
    body::<true>(a, b1, &[], o, m, k, 2 * n)
}

/// The GEMM body of this CPU's build ([`super::simd::gemm_level`]).
fn body<const JFREE: bool>(
    a: &[C],
    b1: &[f64],
    b2: &[f64],
    o: &mut [f64],
    m: usize,
    k: usize,
    len: usize,
) {
    by_gemm_level!(
        body_avx512::<JFREE>(a, b1, b2, o, m, k, len),
        body_avx2::<JFREE>(a, b1, b2, o, m, k, len),
        body_portable::<JFREE>(a, b1, b2, o, m, k, len)
    )
}

/// `out = a * b` (complex row-major), allocating the `J b` scratch: for tests and one-off use;
/// the simulator keeps that scratch in its workspace.
pub fn gemm(a: &[C], b: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    let mut bj = vec![C::new(0.0, 0.0); k * n];
    swap_j(&b[..k * n], &mut bj);
    gemm_j(a, b, &bj, out, m, k, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gemm_matches_naive_product() {
        let (m, k, n) = (3, 4, 5);
        let a: Vec<C> = (0..m * k)
            .map(|i| C::new(i as f64 * 0.3 - 1.0, (i as f64).sin()))
            .collect();
        let b: Vec<C> = (0..k * n)
            .map(|i| C::new((i as f64).cos(), 0.1 * i as f64))
            .collect();
        let mut o = vec![C::default(); m * n];
        gemm(&a, &b, &mut o, m, k, n);
        for i in 0..m {
            for j in 0..n {
                let want: C = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
                assert!((o[i * n + j] - want).norm() < 1e-13);
            }
        }
    }

    /// The AVX2 and AVX-512 tiles and the portable body do the same fused multiply-adds in the
    /// same order, so they agree to the bit, including the tails (odd `n`) and skipped zeros.
    #[test]
    fn dispatched_gemm_is_bit_identical_to_portable_body() {
        for (m, k, n) in [
            (16, 16, 16),
            (3, 5, 7),
            (2, 16, 29),
            (1, 4, 1),
            (5, 3, 40),
            (2, 7, 23),
        ] {
            let a: Vec<C> = (0..m * k)
                .map(|i| {
                    let z = C::new((i as f64 * 0.37).sin(), (i as f64 * 1.3).cos());
                    if i % 3 == 1 {
                        C::default()
                    } else {
                        z
                    }
                })
                .collect();
            let b: Vec<C> = (0..k * n)
                .map(|i| C::new((i as f64 * 0.11).cos(), (i as f64 * 0.7).sin()))
                .collect();
            let mut bj = vec![C::default(); k * n];
            swap_j(&b, &mut bj);
            let (b1, b2) = (as_f64(&b), as_f64(&bj));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let mut slow = vec![0.0; 2 * m * n];
            body_portable::<false>(&a, b1, b2, &mut slow, m, k, 2 * n);
            let mut fast = vec![C::default(); m * n];
            gemm_j(&a, &b, &bj, &mut fast, m, k, n);
            assert_eq!(bits(as_f64(&fast)), bits(&slow), "dispatched {m}x{k}x{n}");
            // Forming J b in the kernel gives the same bits, portable and dispatched.
            let mut jfree = vec![0.0; 2 * m * n];
            body_portable::<true>(&a, b1, &[], &mut jfree, m, k, 2 * n);
            assert_eq!(bits(&jfree), bits(&slow), "portable J-free {m}x{k}x{n}");
            gemm_jfree(&a, &b, &mut fast, m, k, n);
            assert_eq!(
                bits(as_f64(&fast)),
                bits(&slow),
                "dispatched J-free {m}x{k}x{n}"
            );
            #[cfg(target_arch = "x86_64")]
            {
                let mut o = vec![0.0; 2 * m * n];
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                    unsafe { body_avx2::<false>(&a, b1, b2, &mut o, m, k, 2 * n) };
                    assert_eq!(bits(&o), bits(&slow), "avx2 {m}x{k}x{n}");
                    unsafe { body_avx2::<true>(&a, b1, &[], &mut o, m, k, 2 * n) };
                    assert_eq!(bits(&o), bits(&slow), "avx2 J-free {m}x{k}x{n}");
                }
                if std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU supports AVX-512F, AVX2 and FMA (checked just above).
                    unsafe { body_avx512::<false>(&a, b1, b2, &mut o, m, k, 2 * n) };
                    assert_eq!(bits(&o), bits(&slow), "avx512 {m}x{k}x{n}");
                    unsafe { body_avx512::<true>(&a, b1, &[], &mut o, m, k, 2 * n) };
                    assert_eq!(bits(&o), bits(&slow), "avx512 J-free {m}x{k}x{n}");
                }
            }
        }
    }
}
