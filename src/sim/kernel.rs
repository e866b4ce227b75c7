//! The hot inner kernel of dense one-mode gates. A complex product is done as two real
//! axpy streams on interleaved (re, im) rows — `(ar + i ai) y = ar y + ai (J y)` with
//! `J (yr, yi) = (-yi, yr)` — so the inner loop is pure real fused multiply-adds without
//! shuffles. An AVX2+FMA build with the output tile in registers is dispatched at run time
//! (the default x86-64 target has only SSE2); the portable build does the same fused
//! multiply-adds in the same order, so the simulator's and the executor's results are
//! bit-identical on every CPU.

use num_complex::Complex64 as C;

/// View complex data as interleaved reals (shared with the executor's kernels).
pub(crate) fn as_f64(v: &[C]) -> &[f64] {
    // SAFETY: Complex64 is #[repr(C)] { re: f64, im: f64 }, so a slice of n complex numbers
    // is exactly 2n contiguous f64 with the same alignment requirements.
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const f64, v.len() * 2) }
}

/// Mutable [`as_f64`].
pub(crate) fn as_f64_mut(v: &mut [C]) -> &mut [f64] {
    // SAFETY: as in `as_f64`; the borrow is unique.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut f64, v.len() * 2) }
}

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
#[inline(always)]
fn body_portable(a: &[C], b1: &[f64], b2: &[f64], out: &mut [f64], m: usize, k: usize, len: usize) {
    for (i, orow) in out[..m * len].chunks_exact_mut(len).enumerate() {
        scalar_lanes(&a[i * k..(i + 1) * k], b1, b2, orow, 0);
    }
}

/// Lanes `j..` of one output row in plain scalar code (the reference order above).
#[inline(always)]
fn scalar_lanes(arow: &[C], b1: &[f64], b2: &[f64], orow: &mut [f64], j: usize) {
    let len = orow.len();
    for (jj, o) in orow.iter_mut().enumerate().skip(j) {
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for (p, x) in arow.iter().enumerate() {
            if x.re == 0.0 && x.im == 0.0 {
                continue;
            }
            s1 = x.re.mul_add(b1[p * len + jj], s1);
            s2 = x.im.mul_add(b2[p * len + jj], s2);
        }
        *o = s1 + s2;
    }
}

/// Output lanes `j..j + 4V` of one row with `2V` AVX2 accumulators held in registers for the
/// whole `p` loop.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn tile_avx2<const V: usize>(arow: &[C], b1: &[f64], b2: &[f64], orow: &mut [f64], j: usize) {
    use std::arch::x86_64::*;
    let len = orow.len();
    assert!(j + 4 * V <= len && b1.len() >= arow.len() * len && b2.len() >= arow.len() * len);
    let mut s1 = [_mm256_setzero_pd(); V];
    let mut s2 = [_mm256_setzero_pd(); V];
    for (p, x) in arow.iter().enumerate() {
        if x.re == 0.0 && x.im == 0.0 {
            continue;
        }
        let (xr, xi) = (_mm256_set1_pd(x.re), _mm256_set1_pd(x.im));
        let at = p * len + j;
        for v in 0..V {
            // SAFETY: at + 4v + 3 < (p + 1) * len <= b1.len(), b2.len() (asserted above).
            unsafe {
                let y1 = _mm256_loadu_pd(b1.as_ptr().add(at + 4 * v));
                let y2 = _mm256_loadu_pd(b2.as_ptr().add(at + 4 * v));
                s1[v] = _mm256_fmadd_pd(xr, y1, s1[v]);
                s2[v] = _mm256_fmadd_pd(xi, y2, s2[v]);
            }
        }
    }
    for v in 0..V {
        // SAFETY: j + 4v + 3 < len (asserted above).
        unsafe {
            _mm256_storeu_pd(
                orow.as_mut_ptr().add(j + 4 * v),
                _mm256_add_pd(s1[v], s2[v]),
            )
        };
    }
}

/// [`body_portable`] on AVX2: tiles of 16, 8 and 4 lanes, then the (at most 2-lane) tail.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn body_avx2(a: &[C], b1: &[f64], b2: &[f64], out: &mut [f64], m: usize, k: usize, len: usize) {
    for (i, orow) in out[..m * len].chunks_exact_mut(len).enumerate() {
        let arow = &a[i * k..(i + 1) * k];
        let mut j = 0;
        while j + 16 <= len {
            tile_avx2::<4>(arow, b1, b2, orow, j);
            j += 16;
        }
        if j + 8 <= len {
            tile_avx2::<2>(arow, b1, b2, orow, j);
            j += 8;
        }
        if j + 4 <= len {
            tile_avx2::<1>(arow, b1, b2, orow, j);
            j += 4;
        }
        scalar_lanes(arow, b1, b2, orow, j);
    }
}

/// Output lanes `j..j + 8V` of one row with `2V` AVX-512 accumulators in registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn tile_avx512<const V: usize>(arow: &[C], b1: &[f64], b2: &[f64], orow: &mut [f64], j: usize) {
    use std::arch::x86_64::*;
    let len = orow.len();
    assert!(j + 8 * V <= len && b1.len() >= arow.len() * len && b2.len() >= arow.len() * len);
    let mut s1 = [_mm512_setzero_pd(); V];
    let mut s2 = [_mm512_setzero_pd(); V];
    for (p, x) in arow.iter().enumerate() {
        if x.re == 0.0 && x.im == 0.0 {
            continue;
        }
        let (xr, xi) = (_mm512_set1_pd(x.re), _mm512_set1_pd(x.im));
        let at = p * len + j;
        for v in 0..V {
            // SAFETY: at + 8v + 7 < (p + 1) * len <= b1.len(), b2.len() (asserted above).
            unsafe {
                let y1 = _mm512_loadu_pd(b1.as_ptr().add(at + 8 * v));
                let y2 = _mm512_loadu_pd(b2.as_ptr().add(at + 8 * v));
                s1[v] = _mm512_fmadd_pd(xr, y1, s1[v]);
                s2[v] = _mm512_fmadd_pd(xi, y2, s2[v]);
            }
        }
    }
    for v in 0..V {
        // SAFETY: j + 8v + 7 < len (asserted above).
        unsafe {
            _mm512_storeu_pd(
                orow.as_mut_ptr().add(j + 8 * v),
                _mm512_add_pd(s1[v], s2[v]),
            )
        };
    }
}

/// [`body_portable`] on AVX-512: tiles of 32, 16 and 8 lanes, then AVX2's 4-lane tile and
/// the scalar tail.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn body_avx512(a: &[C], b1: &[f64], b2: &[f64], out: &mut [f64], m: usize, k: usize, len: usize) {
    for (i, orow) in out[..m * len].chunks_exact_mut(len).enumerate() {
        let arow = &a[i * k..(i + 1) * k];
        let mut j = 0;
        while j + 32 <= len {
            tile_avx512::<4>(arow, b1, b2, orow, j);
            j += 32;
        }
        if j + 16 <= len {
            tile_avx512::<2>(arow, b1, b2, orow, j);
            j += 16;
        }
        if j + 8 <= len {
            tile_avx512::<1>(arow, b1, b2, orow, j);
            j += 8;
        }
        if j + 4 <= len {
            tile_avx2::<1>(arow, b1, b2, orow, j);
            j += 4;
        }
        scalar_lanes(arow, b1, b2, orow, j);
    }
}

/// Which build of the GEMM body this CPU runs (detected once; `CVC_GEMM=portable|avx2`
/// forces a slower one, to compare them).
#[cfg(target_arch = "x86_64")]
fn gemm_level() -> u8 {
    use std::sync::OnceLock;
    static LEVEL: OnceLock<u8> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        let avx2 = std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma");
        let avx512 = avx2 && std::arch::is_x86_feature_detected!("avx512f");
        match std::env::var("CVC_GEMM").as_deref() {
            Ok("portable") => 0,
            Ok("avx2") => u8::from(avx2),
            _ => 2 * u8::from(avx512) + u8::from(avx2 && !avx512),
        }
    })
}

/// `out (m x n) = a (m x k) * b (k x n)`, complex row-major, given `bj = J b` (see
/// [`swap_j`]); zero entries of `a` are skipped (the checkerboard zeros of squeezing
/// matrices cost nothing). Fused multiply-adds in a fixed order (see [`body_portable`]):
/// the simulator and the executor share it, and its results do not depend on the CPU, so
/// seeded training reproduces everywhere.
pub fn gemm_j(a: &[C], b: &[C], bj: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    assert!(a.len() >= m * k && b.len() >= k * n && bj.len() >= k * n && out.len() >= m * n);
    let (b1, b2) = (as_f64(&b[..k * n]), as_f64(&bj[..k * n]));
    let o = as_f64_mut(&mut out[..m * n]);
    #[cfg(target_arch = "x86_64")]
    match gemm_level() {
        // SAFETY: the CPU supports the features each function was compiled for.
        2 => return unsafe { body_avx512(a, b1, b2, o, m, k, 2 * n) },
        1 => return unsafe { body_avx2(a, b1, b2, o, m, k, 2 * n) },
        _ => {}
    }
    body_portable(a, b1, b2, o, m, k, 2 * n)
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
            body_portable(&a, b1, b2, &mut slow, m, k, 2 * n);
            let mut fast = vec![C::default(); m * n];
            gemm_j(&a, &b, &bj, &mut fast, m, k, n);
            assert_eq!(bits(as_f64(&fast)), bits(&slow), "dispatched {m}x{k}x{n}");
            #[cfg(target_arch = "x86_64")]
            {
                let mut o = vec![0.0; 2 * m * n];
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                    unsafe { body_avx2(&a, b1, b2, &mut o, m, k, 2 * n) };
                    assert_eq!(bits(&o), bits(&slow), "avx2 {m}x{k}x{n}");
                }
                if std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU supports AVX-512F, AVX2 and FMA (checked just above).
                    unsafe { body_avx512(&a, b1, b2, &mut o, m, k, 2 * n) };
                    assert_eq!(bits(&o), bits(&slow), "avx512 {m}x{k}x{n}");
                }
            }
        }
    }
}
