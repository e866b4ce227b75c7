//! The hot inner kernel: complex row-major `out = a (m x k) * b (k x n)` in axpy order
//! (contiguous rows of b and out), compiled twice — generic, and with AVX2+FMA enabled —
//! and dispatched at run time (the default x86-64 target has only SSE2).

use num_complex::Complex64 as C;

#[inline(always)]
fn gemm_body(a: &[C], b: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    for i in 0..m {
        let orow = &mut out[i * n..(i + 1) * n];
        orow.fill(C::new(0.0, 0.0));
        for p in 0..k {
            let x = a[i * k + p];
            if x.re == 0.0 && x.im == 0.0 {
                continue;
            }
            let brow = &b[p * n..(p + 1) * n];
            for (o, y) in orow.iter_mut().zip(brow) {
                // written out so that it compiles to (fused) multiply-adds
                o.re += x.re * y.re - x.im * y.im;
                o.im += x.re * y.im + x.im * y.re;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn gemm_avx2(a: &[C], b: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    gemm_body(a, b, out, m, k, n)
}

fn gemm_generic(a: &[C], b: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    gemm_body(a, b, out, m, k, n)
}

/// `out (m x n) = a (m x k) * b (k x n)`, all row-major; zero entries of `a` are skipped
/// (so the checkerboard zeros of squeezing matrices cost nothing).
pub fn gemm(a: &[C], b: &[C], out: &mut [C], m: usize, k: usize, n: usize) {
    assert!(a.len() >= m * k && b.len() >= k * n && out.len() >= m * n);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function was compiled for.
            unsafe { gemm_avx2(a, b, out, m, k, n) };
            return;
        }
    }
    gemm_generic(a, b, out, m, k, n)
}
