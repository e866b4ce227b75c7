//! The hot inner kernel of dense one-mode gates. A complex product is done as two real
//! axpy streams on interleaved (re, im) rows — `(ar + i ai) y = ar y + ai (J y)` with
//! `J (yr, yi) = (-yi, yr)` — so the inner loop is pure real fused multiply-adds without
//! shuffles. Compiled twice (generic, and with AVX2+FMA enabled) and dispatched at run time,
//! since the default x86-64 target has only SSE2. The executor's dense kernels share the same
//! body through [`gemm_j_exact`], built with AVX2 but without FMA so that their results are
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

#[inline(always)]
fn body<const FMA: bool>(
    a: &[C],
    b1: &[f64],
    b2: &[f64],
    out: &mut [f64],
    m: usize,
    k: usize,
    len: usize,
) {
    for i in 0..m {
        let orow = &mut out[i * len..(i + 1) * len];
        orow.fill(0.0);
        for p in 0..k {
            let x = a[i * k + p];
            if x.re == 0.0 && x.im == 0.0 {
                continue;
            }
            let r1 = &b1[p * len..(p + 1) * len];
            let r2 = &b2[p * len..(p + 1) * len];
            for ((o, y1), y2) in orow.iter_mut().zip(r1).zip(r2) {
                if FMA {
                    *o = x.re.mul_add(*y1, x.im.mul_add(*y2, *o));
                } else {
                    *o += x.re * y1 + x.im * y2;
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn body_avx2(a: &[C], b1: &[f64], b2: &[f64], out: &mut [f64], m: usize, k: usize, len: usize) {
    body::<true>(a, b1, b2, out, m, k, len)
}

/// `out (m x n) = a (m x k) * b (k x n)`, complex row-major, given `bj = J b` (see
/// [`swap_j`]); zero entries of `a` are skipped (the checkerboard zeros of squeezing
/// matrices cost nothing).
pub fn gemm_j(a: &[C], b: &[C], bj: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    assert!(a.len() >= m * k && b.len() >= k * n && bj.len() >= k * n && out.len() >= m * n);
    let (b1, b2) = (as_f64(&b[..k * n]), as_f64(&bj[..k * n]));
    let o = as_f64_mut(&mut out[..m * n]);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function was compiled for.
            unsafe { body_avx2(a, b1, b2, o, m, k, 2 * n) };
            return;
        }
    }
    body::<false>(a, b1, b2, o, m, k, 2 * n)
}

/// [`gemm_j`] without fused multiply-adds on any CPU (AVX2 when present, else baseline; the
/// same products and sums in both, so bit-identical results everywhere): the executor's dense
/// kernels, whose results must not depend on the machine (seeded training reproduces).
pub(crate) fn gemm_j_exact(
    a: &[C],
    b: &[C],
    bj: &[C],
    out: &mut [C],
    m: usize,
    k: usize,
    n: usize,
) {
    assert!(a.len() >= m * k && b.len() >= k * n && bj.len() >= k * n && out.len() >= m * n);
    let (b1, b2) = (as_f64(&b[..k * n]), as_f64(&bj[..k * n]));
    let o = as_f64_mut(&mut out[..m * n]);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { body_avx2_exact(a, b1, b2, o, m, k, 2 * n) };
            return;
        }
    }
    body::<false>(a, b1, b2, o, m, k, 2 * n)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn body_avx2_exact(
    a: &[C],
    b1: &[f64],
    b2: &[f64],
    out: &mut [f64],
    m: usize,
    k: usize,
    len: usize,
) {
    body::<false>(a, b1, b2, out, m, k, len)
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
}
