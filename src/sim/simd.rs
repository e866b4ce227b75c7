//! The SIMD plumbing the simulator's and the executor's kernels share: complex data viewed as
//! interleaved reals, the CPU's build level and the run-time dispatch between an AVX2 + FMA build
//! and the portable one, and the lane primitives (complex dot products, axpys, products and
//! conjugate multiply-accumulates) with their AVX2 forms. Every AVX2 form does the same fused
//! multiply-adds in the same order as its portable form (`mul_add` is correctly rounded
//! everywhere, in hardware or in libm), so results do not depend on the CPU.

use num_complex::Complex64 as C;

/// View complex data as interleaved reals (shared with the executor's kernels).
#[inline]
pub(crate) fn as_f64(v: &[C]) -> &[f64] {
    // SAFETY: Complex64 is #[repr(C)] { re: f64, im: f64 }, so a slice of n complex numbers
    // is exactly 2n contiguous f64 with the same alignment requirements.
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const f64, v.len() * 2) }
}

/// Mutable [`as_f64`].
#[inline]
pub(crate) fn as_f64_mut(v: &mut [C]) -> &mut [f64] {
    // SAFETY: as in `as_f64`; the borrow is unique.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut f64, v.len() * 2) }
}

/// Which build of the GEMM body this CPU runs (detected once; `CVC_GEMM=portable|avx2`
/// forces a slower one, to compare them).
#[cfg(target_arch = "x86_64")]
pub(crate) fn gemm_level() -> u8 {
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

/// Runs the build of a GEMM body that this CPU takes ([`gemm_level`]): `$avx512` at level 2,
/// `$avx2` at level 1, else `$portable`; shared by [`super::kernel`] and
/// [`super::kernel_real`].
macro_rules! by_gemm_level {
    ($avx512:expr, $avx2:expr, $portable:expr) => {{
        #[cfg(target_arch = "x86_64")]
        match $crate::sim::simd::gemm_level() {
            // SAFETY: the CPU supports the features each build was compiled for.
            2 => return unsafe { $avx512 },
            1 => return unsafe { $avx2 },
            _ => {}
        }
        $portable
    }};
}
pub(crate) use by_gemm_level;

/// Defines a public kernel `$name` that runs its `_impl` body compiled for AVX2+FMA when the CPU has them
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
pub(crate) use dispatch;

#[inline]
pub(crate) fn cj(z: C, conj: bool) -> C {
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
pub(crate) fn dot_conj(u: &[C], x: &[C]) -> C {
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
pub(crate) fn dot_conj_tail(mut p: [f64; 8], mut q: [f64; 8], a: &[f64], b: &[f64]) -> C {
    for j in 0..a.len().min(b.len()) {
        p[j] = a[j].mul_add(b[j], p[j]);
        q[j] = a[j].mul_add(b[j ^ 1], q[j]);
    }
    let even = |v: &[f64; 8]| (v[0] + v[2]) + (v[4] + v[6]);
    let odd = |v: &[f64; 8]| (v[1] + v[3]) + (v[5] + v[7]);
    C::new(even(&p) + odd(&p), even(&q) - odd(&q))
}

/// [`dot_conj`]'s eight lanes in two AVX2 registers each for `p` and `q` (LLVM's build of
/// the lane arrays uses four 128-bit ones), then its [`dot_conj_tail`]: the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) fn dot_conj_avx2(u: &[C], x: &[C]) -> C {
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
pub(crate) fn row_dot(x: &[C], y: &[C], simd: bool) -> C {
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

/// `out[j] = fma(direct[j % 2], v[j], fma(swapped[j % 2], v[j ^ 1], out[j]))` on
/// interleaved reals, in eight-lane chunks (see [`dot_conj`]): every complex axpy below is this
/// with the right coefficients.
#[inline(always)]
pub(crate) fn axpy_lanes(direct: [f64; 2], swapped: [f64; 2], v: &[C], out: &mut [C]) {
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
pub(crate) fn axpy(a: C, x: &[C], out: &mut [C]) {
    axpy_lanes([a.re, a.re], [-a.im, a.im], x, out)
}

/// `out += conj(u) * a` elementwise: `re += ar ur + ai ui`, `im += ai ur - ar ui`.
#[inline(always)]
pub(crate) fn axpy_conj(a: C, u: &[C], out: &mut [C]) {
    axpy_lanes([a.re, -a.re], [a.im, a.im], u, out)
}

/// `x d` as `re = fma(xr, dr, -(xi di))`, `im = fma(xi, dr, xr di)`: the rounding of AVX's
/// `fmaddsub`, so [`cmul_run`]'s scalar tail and SIMD body give the same bits.
#[inline(always)]
pub(crate) fn cmul1(x: C, d: C) -> C {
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
pub(crate) unsafe fn cmul_run(src: *const f64, dst: *mut f64, n: usize, d: C, simd: bool) {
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
pub(crate) unsafe fn cmul2_avx2(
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
pub(crate) unsafe fn cmul_at(src: *const f64, dst: *mut f64, q: usize, d: C) {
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
pub(crate) unsafe fn cmul_lanes(src: *const f64, dst: *mut f64, d: &[C], conj: bool, simd: bool) {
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

/// `o += conj(a) b` for one element, the real and imaginary parts each a chain of two fused
/// multiply-adds: `re = fma(ar, br, fma(ai, bi, re))`, `im = fma(ar, bi, fma(-ai, br, im))`.
/// Every conjugate multiply-accumulate of the closed forms' row dot products is this.
#[inline(always)]
pub(crate) fn conj_mul_add(o: &mut C, a: C, b: C) {
    o.re = a.re.mul_add(b.re, a.im.mul_add(b.im, o.re));
    o.im = a.re.mul_add(b.im, (-a.im).mul_add(b.re, o.im));
}

/// [`conj_mul_add`] elementwise; on AVX2 + FMA (`simd`, only where the CPU has them) two
/// elements per register, the same operations.
#[inline(always)]
pub(crate) fn conj_mul_acc(a: &[C], b: &[C], out: &mut [C], simd: bool) {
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
pub(crate) fn conj_mul_acc_avx2(a: &[C], b: &[C], out: &mut [C]) -> usize {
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
pub(crate) unsafe fn conj_mul_add2_avx2(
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

/// `Re sum dA ∘ W` (with `conj`: `Re sum conj(dA) ∘ W`): a parameter derivative from weights.
/// On interleaved reals `Re(a b) = ar br - ai bi` (`+ ai bi` for `conj(a) b`): sixteen lane
/// sums of elementwise fused multiply-adds, even lanes added and odd lanes subtracted (or
/// added), in a fixed order so results do not depend on the build.
#[inline(always)]
pub(crate) fn contract_impl(da: &[C], w: &[C], conj: bool, simd: bool) -> f64 {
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
pub(crate) fn contract_lanes_avx2(a: &[f64], b: &[f64], p: &mut [f64; 16]) {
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
