//! A dense `c^k x c^k` matrix on `k` axes at once (the exact multi-mode operators: CXgate,
//! CZgate, an Interferometer on three or more modes), its adjoint and its derivative weights.
//!
//! The joint index of the `k` axes is their digits in base `c`, the first listed axis the
//! most significant (as [`crate::sim::gates::exact::gaussian_unitary`] writes its matrices):
//! for every assignment of the other axes the `c^k` entries are gathered, multiplied and
//! scattered back.

use super::layout::Geometry;
use num_complex::Complex64 as C;

/// Scratch [`joint_apply`] needs for a matrix on `k` axes: the gathered and the multiplied
/// vectors, `2 c^k`.
pub fn joint_scratch_len(c: usize, k: usize) -> usize {
    2 * c.pow(k as u32)
}

/// The flat offset of joint index `j` from a base: its base-`c` digits times the strides.
fn offset(g: &Geometry, axes: &[usize], mut j: usize) -> usize {
    let mut off = 0;
    for &ax in axes.iter().rev() {
        off += (j % g.c) * g.stride(ax);
        j /= g.c;
    }
    off
}

/// `out = A inp` (`adjoint`: `A^H inp`; `conj`: the conjugate of `A` in place of `A`), `A`
/// of `c^k x c^k` row-major on `axes`; `scratch` of [`joint_scratch_len`].
#[allow(clippy::too_many_arguments)]
pub fn joint_apply(
    g: &Geometry,
    axes: &[usize],
    m: &[C],
    conj: bool,
    adjoint: bool,
    inp: &[C],
    out: &mut [C],
    scratch: &mut [C],
) {
    let d = g.c.pow(axes.len() as u32);
    debug_assert_eq!(m.len(), d * d);
    let (x, y) = scratch[..2 * d].split_at_mut(d);
    // The entry A'[r][s] actually applied: A, conj(A), A^H = conj(A)^T or A^T.
    let entry = |r: usize, s: usize| {
        let z = if adjoint { m[s * d + r] } else { m[r * d + s] };
        if conj != adjoint {
            z.conj()
        } else {
            z
        }
    };
    for base in 0..g.len {
        if axes
            .iter()
            .any(|&ax| !(base / g.stride(ax)).is_multiple_of(g.c))
        {
            continue;
        }
        for (j, xj) in x.iter_mut().enumerate() {
            *xj = inp[base + offset(g, axes, j)];
        }
        for (r, yr) in y.iter_mut().enumerate() {
            let mut acc = C::new(0.0, 0.0);
            for (s, xs) in x.iter().enumerate() {
                acc += entry(r, s) * xs;
            }
            *yr = acc;
        }
        for (j, yj) in y.iter().enumerate() {
            out[base + offset(g, axes, j)] = *yj;
        }
    }
}

/// `W[r][s] = sum conj(gout[..r..]) psi[..s..]` over every assignment of the other axes
/// (overwritten, `c^k x c^k`): `Re <gout, dA psi> = Re sum dA ∘ W` (see [`super`]);
/// `scratch` of [`joint_scratch_len`].
pub fn joint_weights(
    g: &Geometry,
    axes: &[usize],
    gout: &[C],
    psi: &[C],
    w: &mut [C],
    scratch: &mut [C],
) {
    let d = g.c.pow(axes.len() as u32);
    let w = &mut w[..d * d];
    w.fill(C::new(0.0, 0.0));
    let (x, y) = scratch[..2 * d].split_at_mut(d);
    for base in 0..g.len {
        if axes
            .iter()
            .any(|&ax| !(base / g.stride(ax)).is_multiple_of(g.c))
        {
            continue;
        }
        for j in 0..d {
            let off = base + offset(g, axes, j);
            x[j] = gout[off].conj();
            y[j] = psi[off];
        }
        for (r, xr) in x.iter().enumerate() {
            for (wv, ys) in w[r * d..(r + 1) * d].iter_mut().zip(y.iter()) {
                *wv += xr * ys;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reference: the full `c^axes` operator built as the tensor product with identities.
    fn full_apply(g: &Geometry, axes: &[usize], m: &[C], inp: &[C]) -> Vec<C> {
        let d = g.c.pow(axes.len() as u32);
        let joint_of = |i: usize| {
            axes.iter()
                .fold(0, |acc, &ax| acc * g.c + (i / g.stride(ax)) % g.c)
        };
        let rest_of = |i: usize| i - offset(g, axes, joint_of(i));
        let mut out = vec![C::new(0.0, 0.0); g.len];
        for (i, o) in out.iter_mut().enumerate() {
            for (k, v) in inp.iter().enumerate() {
                if rest_of(i) == rest_of(k) {
                    *o += m[joint_of(i) * d + joint_of(k)] * v;
                }
            }
        }
        out
    }

    #[test]
    fn joint_apply_matches_the_tensor_product_and_its_adjoint() {
        let c = 3;
        let g = Geometry::new(c, 4);
        let axes = [2, 0, 3];
        let d = c.pow(3);
        let val = |i: usize, t: f64| C::new((i as f64 * 0.37 + t).sin(), (i as f64 * 0.91).cos());
        let m: Vec<C> = (0..d * d).map(|i| val(i, 0.2)).collect();
        let inp: Vec<C> = (0..g.len).map(|i| val(i, 1.3)).collect();
        let mut out = vec![C::new(0.0, 0.0); g.len];
        let mut ks = vec![C::new(0.0, 0.0); joint_scratch_len(c, 3)];
        joint_apply(&g, &axes, &m, false, false, &inp, &mut out, &mut ks);
        let want = full_apply(&g, &axes, &m, &inp);
        for (a, b) in out.iter().zip(&want) {
            assert!((a - b).norm() < 1e-12);
        }
        // <y, A x> = <A^H y, x> and conj: conj(A) x = conj(A conj(x)).
        let y: Vec<C> = (0..g.len).map(|i| val(i, 2.9)).collect();
        let mut ahy = vec![C::new(0.0, 0.0); g.len];
        joint_apply(&g, &axes, &m, false, true, &y, &mut ahy, &mut ks);
        let lhs: C = y.iter().zip(&out).map(|(a, b)| a.conj() * b).sum();
        let rhs: C = ahy.iter().zip(&inp).map(|(a, b)| a.conj() * b).sum();
        assert!((lhs - rhs).norm() < 1e-10);
        let cin: Vec<C> = inp.iter().map(|z| z.conj()).collect();
        let mut cout = vec![C::new(0.0, 0.0); g.len];
        joint_apply(&g, &axes, &m, true, false, &cin, &mut cout, &mut ks);
        for (a, b) in cout.iter().zip(&out) {
            assert!((a - b.conj()).norm() < 1e-12);
        }
        // Re <y, dA x> = Re sum dA ∘ W for any dA (here the matrix itself).
        let mut w = vec![C::new(0.0, 0.0); d * d];
        joint_weights(&g, &axes, &y, &inp, &mut w, &mut ks);
        let by_w: f64 = m.iter().zip(&w).map(|(a, b)| (a * b).re).sum();
        assert!((lhs.re - by_w).abs() < 1e-10, "{} vs {by_w}", lhs.re);
    }
}
