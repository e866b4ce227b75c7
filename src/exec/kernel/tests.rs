//! The kernels against naive full matrices and the complex forms, and every AVX2 build against
//! its portable body bit for bit.

use super::dense::{dense_apply_banded_impl, dense_weights_banded_impl};
use super::diag::{diag_apply_impl, diag_scale_impl};
use super::groups::group_weights_impl;
use super::sector::{sector_apply_real_body, sector_apply_transposed_impl, sector_weights_impl};
use super::*;
use crate::sim::simd::{axpy, cj, contract_impl};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rnd(r: &mut ChaCha8Rng, n: usize) -> Vec<C> {
    (0..n)
        .map(|_| C::new(r.random::<f64>() - 0.5, r.random::<f64>() - 0.5))
        .collect()
}

/// The exact bits of a complex vector, to compare builds.
fn bits(v: &[C]) -> Vec<(u64, u64)> {
    v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
}

/// Index digits of flat index `i`.
fn digits(g: &Geometry, i: usize) -> Vec<usize> {
    (0..g.axes).map(|a| (i / g.stride(a)) % g.c).collect()
}

/// Naive reference: full matrix element of a map given by `f(out_digits, in_digits)`.
fn naive(g: &Geometry, f: &dyn Fn(&[usize], &[usize]) -> C, inp: &[C]) -> Vec<C> {
    (0..g.len)
        .map(|i| {
            let di = digits(g, i);
            (0..g.len).map(|j| f(&di, &digits(g, j)) * inp[j]).sum()
        })
        .collect()
}

fn close(a: &[C], b: &[C]) {
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).norm() < 1e-12, "{x} vs {y}");
    }
}

/// A real core between phases, `U = diag(l) A diag(r)`, prepared and unprepared, forward
/// and adjoint, on every axis of a ket and with `conj` (a bra axis), equals the complex
/// kernel on the composed matrix; `diag_scale` equals `diag_apply`.
#[test]
fn real_core_kernels_match_the_complex_kernels() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    for (c, axes) in [(5usize, 3usize), (16, 2), (3, 1)] {
        let g = Geometry::new(c, axes);
        let inp = rnd(&mut r, g.len);
        let a: Vec<C> = rnd(&mut r, c * c)
            .iter()
            .map(|z| C::new(z.re, 0.0))
            .collect();
        let phase = |k: f64| -> Vec<C> {
            (0..c)
                .map(|n| C::from_polar(1.0, k * n as f64 + 0.2))
                .collect()
        };
        let (l, rr) = (phase(0.7), phase(-1.3));
        let one = vec![C::new(1.0, 0.0); c];
        let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, c)];
        let mut pre = vec![C::new(0.0, 0.0); dense_prepared_len(c)];
        let (mut want, mut got) = (vec![C::default(); g.len], vec![C::default(); g.len]);
        for axis in 0..axes {
            let s = g.stride(axis);
            for (left, right) in [(false, false), (true, false), (false, true), (true, true)] {
                let lv = if left { &l } else { &one };
                let rv = if right { &rr } else { &one };
                let u: Vec<C> = (0..c * c).map(|i| lv[i / c] * a[i] * rv[i % c]).collect();
                for conj in [false, true] {
                    let cj2 = |v: &[C], on: bool, n: usize| if on { v[n].conj() } else { v[n] };
                    dense_apply(&g, s, &u, conj, &inp, &mut want, &mut ks);
                    let (pin, pout) = (|n| cj2(rv, conj, n), |n| cj2(lv, conj, n));
                    dense_real_prepare(c, s, &a, false, pin, pout, &mut pre);
                    dense_real_apply_prepared(&g, s, &pre, right, left, &inp, &mut got, &mut ks);
                    close(&got, &want);
                    dense_adjoint(&g, s, &u, conj, &inp, &mut want, &mut ks);
                    let (pin, pout) = (|n| cj2(lv, !conj, n), |n| cj2(rv, !conj, n));
                    dense_real_prepare(c, s, &a, true, pin, pout, &mut pre);
                    dense_real_apply_prepared(&g, s, &pre, left, right, &inp, &mut got, &mut ks);
                    close(&got, &want);
                }
            }
            for adjoint in [false, true] {
                if adjoint {
                    dense_adjoint(&g, s, &a, false, &inp, &mut want, &mut ks);
                } else {
                    dense_apply(&g, s, &a, false, &inp, &mut want, &mut ks);
                }
                dense_real_apply(&g, s, &a, adjoint, &inp, &mut got, &mut ks);
                close(&got, &want);
            }
            diag_apply(&g, s, &l, false, &inp, &mut want);
            got.copy_from_slice(&inp);
            diag_scale(&g, s, &l, &mut got);
            assert_eq!(got, want);
        }
    }
}

/// The real sector kernel on `real` blocks: the dispatched build equals its baseline bit
/// for bit, and both equal the complex sector kernel's values (forward and adjoint).
fn assert_real_sector_kernel(
    t: &SectorTable,
    offs: &SectorOffsets,
    len: usize,
    real: &[C],
    inp: &[C],
) {
    let mut pre = vec![C::new(0.0, 0.0); sector_real_prepared_len(t)];
    sector_real_prepare(t, real, &mut pre);
    let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(len, t.c)];
    for adjoint in [false, true] {
        let (mut a, mut b, mut want) = (
            vec![C::new(0.0, 0.0); len],
            vec![C::new(0.0, 0.0); len],
            vec![C::new(0.0, 0.0); len],
        );
        sector_apply_real(t, offs, &pre, adjoint, inp, &mut a, &mut ks);
        sector_apply_real_body(t, offs, &pre, adjoint, inp, &mut b, &mut ks, false);
        assert_eq!(bits(&a), bits(&b), "adjoint {adjoint}");
        if adjoint {
            sector_adjoint(t, offs, real, false, inp, &mut want, &mut ks);
        } else {
            sector_apply(t, offs, real, false, inp, &mut want, &mut ks);
        }
        for (x, y) in a.iter().zip(&want) {
            assert!(
                (x - y).norm() < 1e-12,
                "real sector kernel (adjoint {adjoint})"
            );
        }
    }
}

/// The real sector kernel at a cutoff whose blocks take the sixteen-row tiles too (sizes
/// up to 16, padded to 16).
#[test]
fn real_sector_kernel_builds_agree_with_sixteen_row_blocks() {
    let mut r = ChaCha8Rng::seed_from_u64(5);
    let g = Geometry::new(16, 2);
    let t = SectorTable::new(16, false);
    let offs = SectorOffsets::new(&g, 0, 1, &t);
    let real: Vec<C> = rnd(&mut r, t.data_len)
        .iter()
        .map(|z| C::new(z.re, 0.0))
        .collect();
    let inp = rnd(&mut r, g.len);
    assert_real_sector_kernel(&t, &offs, g.len, &real, &inp);
}

/// The AVX2 builds of the group weights (register accumulation on the last axis, AVX2 row
/// dot products off it), their contraction, the banded weights and the phase passes give the baseline's bits
/// at cutoffs with eight-lane rows and odd tails.
#[test]
fn simd_group_weights_and_phase_passes_match_the_baseline_bits() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    for c in [9, 16] {
        let g = Geometry::new(c, 3);
        let (x, y) = (rnd(&mut r, g.len), rnd(&mut r, g.len));
        let d = rnd(&mut r, c);
        let groups = [
            Group::Diag(0),
            Group::Diag(-1),
            Group::Diag(2),
            Group::Col(c - 1),
            Group::Col(0),
        ];
        for s in [1, c, c * c] {
            let (mut fast, mut base) =
                (vec![C::new(0.0, 0.0); 5 * c], vec![C::new(0.0, 0.0); 5 * c]);
            group_weights(&g, s, None, &groups, &x, &y, &mut fast);
            group_weights_impl(&g, s, None, &groups, &x, &y, &mut base, false);
            assert_eq!(bits(&fast), bits(&base), "group weights c={c} s={s}");
            for conj in [false, true] {
                let (got, want) = (
                    contract(&fast, &x, conj),
                    contract_impl(&fast, &x, conj, false),
                );
                assert_eq!(got.to_bits(), want.to_bits(), "contract c={c} conj={conj}");
            }
            let (mut wa, mut wb) = (vec![C::new(0.0, 0.0); c * c], vec![C::new(0.0, 0.0); c * c]);
            dense_weights_banded(&g, s, 2, &x, &y, &mut wa);
            dense_weights_banded_impl(&g, s, 2, &x, &y, &mut wb, false);
            assert_eq!(bits(&wa), bits(&wb), "banded weights c={c} s={s}");
            for conj in [false, true] {
                let (mut a, mut b) = (vec![C::new(0.0, 0.0); g.len], vec![C::new(0.0, 0.0); g.len]);
                diag_apply(&g, s, &d, conj, &x, &mut a);
                diag_apply_impl(&g, s, &d, conj, &x, &mut b, false);
                assert_eq!(bits(&a), bits(&b), "diag_apply c={c} s={s} conj={conj}");
            }
            let (mut a, mut b) = (x.clone(), x.clone());
            diag_scale(&g, s, &d, &mut a);
            diag_scale_impl(&g, s, &d, &mut b, false);
            assert_eq!(bits(&a), bits(&b), "diag_scale c={c} s={s}");
        }
    }
}

/// The banded map on the last axis (one sum per output in a register) gives the bits of
/// the row form it replaced: an `axpy` of each nonzero band entry into the output, in
/// order from 0, with the band's zeros skipped.
#[test]
fn banded_map_on_the_last_axis_keeps_the_row_form_bits() {
    let mut r = ChaCha8Rng::seed_from_u64(13);
    for c in [5, 16] {
        let g = Geometry::new(c, 2);
        let inp = rnd(&mut r, g.len);
        let mut m = rnd(&mut r, c * c);
        m[c + 1] = C::new(0.0, 0.0);
        for band in [1, 2] {
            let mut got = vec![C::new(0.0, 0.0); g.len];
            dense_apply_banded(&g, 1, band, &m, &inp, &mut got);
            let mut want = vec![C::new(0.0, 0.0); g.len];
            for (ib, ob) in inp.chunks_exact(c).zip(want.chunks_exact_mut(c)) {
                for row in 0..c {
                    for n in row.saturating_sub(band)..(row + band + 1).min(c) {
                        if m[row * c + n] != C::new(0.0, 0.0) {
                            axpy(m[row * c + n], &ib[n..n + 1], &mut ob[row..row + 1]);
                        }
                    }
                }
            }
            assert_eq!(bits(&got), bits(&want), "c={c} band={band}");
        }
    }
}

#[test]
fn kernels_match_naive_full_matrices() {
    let mut r = ChaCha8Rng::seed_from_u64(7);
    let g = Geometry::new(3, 3);
    let inp = rnd(&mut r, g.len);
    let gout = rnd(&mut r, g.len);
    let m = rnd(&mut r, 9);
    for axis in 0..3 {
        for conj in [false, true] {
            let s = g.stride(axis);
            let others_eq = |o: &[usize], i: &[usize], skip: &[usize]| {
                (0..3).all(|a| skip.contains(&a) || o[a] == i[a])
            };
            let f = |o: &[usize], i: &[usize]| {
                if others_eq(o, i, &[axis]) {
                    cj(m[o[axis] * 3 + i[axis]], conj)
                } else {
                    C::new(0.0, 0.0)
                }
            };
            let mut out = vec![C::new(0.0, 0.0); g.len];
            let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, 3)];
            dense_apply(&g, s, &m, conj, &inp, &mut out, &mut ks);
            close(&out, &naive(&g, &f, &inp));
            // adjoint: <gout, A inp> = <A^H gout, inp>
            let mut adj = vec![C::new(0.0, 0.0); g.len];
            dense_adjoint(&g, s, &m, conj, &gout, &mut adj, &mut ks);
            let lhs: C = gout.iter().zip(&out).map(|(a, b)| a.conj() * b).sum();
            let rhs: C = adj.iter().zip(&inp).map(|(a, b)| a.conj() * b).sum();
            assert!((lhs - rhs).norm() < 1e-12);
            // weights: Re<gout, A inp> = contract(A, W)
            let mut w = vec![C::new(0.0, 0.0); 9];
            dense_weights(&g, s, &gout, &inp, &mut w, &mut ks);
            assert!((contract(&m, &w, conj) - lhs.re).abs() < 1e-12);
            // diagonal
            let d = &m[..3];
            let fd = |o: &[usize], i: &[usize]| {
                if others_eq(o, i, &[]) {
                    cj(d[o[axis]], conj)
                } else {
                    C::new(0.0, 0.0)
                }
            };
            diag_apply(&g, s, d, conj, &inp, &mut out);
            close(&out, &naive(&g, &fd, &inp));
            let mut wd = vec![C::new(0.0, 0.0); 3];
            diag_weights(&g, s, &gout, &inp, &mut wd);
            let lhs: C = gout.iter().zip(&out).map(|(a, b)| a.conj() * b).sum();
            assert!((contract(d, &wd, conj) - lhs.re).abs() < 1e-12);
        }
    }
    // sectors on axes (2, 0) and (0, 1), both structures
    for diff in [false, true] {
        let t = SectorTable::new(3, diff);
        assert_eq!(t.pairs.len(), 9);
        let data = rnd(&mut r, t.data_len);
        let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, 3)];
        for (a, b) in [(2usize, 0usize), (0, 1)] {
            let offs = SectorOffsets::new(&g, a, b, &t);
            for conj in [false, true] {
                let f = |o: &[usize], i: &[usize]| {
                    let rest = (0..3).all(|x| x == a || x == b || o[x] == i[x]);
                    match t.index((o[a], o[b]), (i[a], i[b])) {
                        Some(k) if rest => cj(data[k], conj),
                        _ => C::new(0.0, 0.0),
                    }
                };
                let mut out = vec![C::new(0.0, 0.0); g.len];
                sector_apply(&t, &offs, &data, conj, &inp, &mut out, &mut ks);
                close(&out, &naive(&g, &f, &inp));
                let mut adj = vec![C::new(0.0, 0.0); g.len];
                sector_adjoint(&t, &offs, &data, conj, &gout, &mut adj, &mut ks);
                let lhs: C = gout.iter().zip(&out).map(|(x, y)| x.conj() * y).sum();
                let rhs: C = adj.iter().zip(&inp).map(|(x, y)| x.conj() * y).sum();
                assert!((lhs - rhs).norm() < 1e-12);
                let mut w = vec![C::new(0.0, 0.0); t.data_len];
                sector_weights(&t, &offs, &gout, &inp, &mut w, &mut ks);
                assert!((contract(&data, &w, conj) - lhs.re).abs() < 1e-12);
            }
        }
    }
}

/// Each dispatched kernel (AVX2+FMA build) against its `_impl` body in the baseline build
/// (where `mul_add` is libm's correctly rounded `fma`): the same bits.
#[test]
fn dispatched_kernels_are_bit_identical_to_baseline_bodies() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    let g = Geometry::new(5, 3);
    let (inp, gout) = (rnd(&mut r, g.len), rnd(&mut r, g.len));
    let mut ks = vec![C::new(0.0, 0.0); dense_scratch_len(g.len, 5)];
    let mut ks2 = ks.clone();
    for diff in [false, true] {
        let t = SectorTable::new(5, diff);
        let data = rnd(&mut r, t.data_len);
        let mut data_t = vec![C::new(0.0, 0.0); t.data_len];
        sector_transpose(&t, &data, &mut data_t);
        let offs = SectorOffsets::new(&g, 0, 2, &t);
        for conj in [false, true] {
            let (mut a, mut b) = (vec![C::new(0.0, 0.0); g.len], vec![C::new(0.0, 0.0); g.len]);
            sector_apply_transposed(&t, &offs, &data_t, conj, &inp, &mut a, &mut ks);
            sector_apply_transposed_impl(&t, &offs, &data_t, conj, &inp, &mut b, &mut ks2);
            assert_eq!(bits(&a), bits(&b));
            sector_adjoint(&t, &offs, &data, conj, &gout, &mut a, &mut ks);
            sector_apply_transposed_impl(&t, &offs, &data, !conj, &gout, &mut b, &mut ks2);
            assert_eq!(bits(&a), bits(&b));
            let contracted = contract(&data, &inp[..t.data_len], conj);
            let baseline = contract_impl(&data, &inp[..t.data_len], conj, false);
            assert_eq!(contracted.to_bits(), baseline.to_bits());
        }
        let (mut wa, mut wb) = (
            vec![C::new(0.0, 0.0); t.data_len],
            vec![C::new(0.0, 0.0); t.data_len],
        );
        sector_weights(&t, &offs, &gout, &inp, &mut wa, &mut ks);
        sector_weights_impl(&t, &offs, &gout, &inp, &mut wb, &mut ks2);
        assert_eq!(bits(&wa), bits(&wb));
        if !t.diff {
            // Real blocks: both tile builds give the same bits, and the complex kernels'
            // values (forward and adjoint).
            let real: Vec<C> = data.iter().map(|z| C::new(z.re, 0.0)).collect();
            assert_real_sector_kernel(&t, &offs, g.len, &real, &inp);
            // Two-axis groups: dispatched against baseline, and against the definition.
            let two = Some(SectorAxes {
                table: &t,
                offs: &offs,
            });
            let groups = [
                Group::Shift2(1, -1),
                Group::Shift2(-1, 1),
                Group::SectorEdges,
            ];
            let n: usize = groups.iter().map(|gr| gr.len(5)).sum();
            let (mut fast, mut base) = (vec![C::new(0.0, 0.0); n], vec![C::new(0.0, 0.0); n]);
            group_weights(&g, 5, two, &groups, &gout, &inp, &mut fast);
            group_weights_impl(&g, 5, two, &groups, &gout, &inp, &mut base, false);
            assert_eq!(bits(&fast), bits(&base));
            let pair = |a: usize, b: usize| -> C {
                offs.bases
                    .iter()
                    .map(|&o| gout[o + a].conj() * inp[o + b])
                    .sum()
            };
            let (sa, sb) = (offs.stride_a, offs.stride_b);
            for (e, w) in fast[..25].iter().enumerate() {
                let (q0, q1) = (e / 5, e % 5);
                let want = if q0 + 1 < 5 && q1 >= 1 {
                    pair(q0 * sa + q1 * sb, (q0 + 1) * sa + (q1 - 1) * sb)
                } else {
                    C::new(0.0, 0.0)
                };
                assert!((w - want).norm() < 1e-12, "shift (1, -1) entry {e}");
            }
            let mut e = 50;
            for &(start, size, _) in t.blocks.iter().skip(5) {
                let (first, last) = (offs.elem[start], offs.elem[start + size - 1]);
                for &m in &offs.elem[start..start + size] {
                    assert!((fast[e] - pair(m, first)).norm() < 1e-12);
                    assert!((fast[e + 1] - pair(m, last)).norm() < 1e-12);
                    e += 2;
                }
            }
            assert_eq!(e, n);
        }
    }
    let m = rnd(&mut r, 25);
    for s in [1, 5, 25] {
        let groups = [
            Group::Diag(0),
            Group::Diag(-2),
            Group::Diag(1),
            Group::Col(4),
            Group::Col(0),
        ];
        let (mut fast, mut base) = (vec![C::new(0.0, 0.0); 25], vec![C::new(0.0, 0.0); 25]);
        group_weights(&g, s, None, &groups, &gout, &inp, &mut fast);
        group_weights_impl(&g, s, None, &groups, &gout, &inp, &mut base, false);
        assert_eq!(bits(&fast), bits(&base));
        // and the values: sum over the other digits of conj(gout[.., i, ..]) inp[.., k, ..]
        for (gi, gr) in groups.iter().enumerate() {
            for e in 0..5 {
                let (i, k) = match *gr {
                    Group::Diag(d) => (e as isize, e as isize + d),
                    Group::Col(n) => (e as isize, n as isize),
                    _ => unreachable!("one-axis groups only"),
                };
                let naive: C = if (0..5).contains(&k) {
                    (0..g.len)
                        .filter(|&j| (j / s) % 5 == i as usize)
                        .map(|j| gout[j].conj() * inp[(j as isize + (k - i) * s as isize) as usize])
                        .sum()
                } else {
                    C::new(0.0, 0.0)
                };
                assert!(
                    (fast[gi * 5 + e] - naive).norm() < 1e-12,
                    "group {gr:?} pair {e}"
                );
            }
        }
        let (mut wa, mut wb) = (vec![C::new(0.0, 0.0); 25], vec![C::new(0.0, 0.0); 25]);
        dense_weights_banded(&g, s, 2, &gout, &inp, &mut wa);
        dense_weights_banded_impl(&g, s, 2, &gout, &inp, &mut wb, false);
        assert_eq!(bits(&wa), bits(&wb));
        let (mut a, mut b) = (vec![C::new(0.0, 0.0); g.len], vec![C::new(0.0, 0.0); g.len]);
        dense_apply_banded(&g, s, 1, &m, &inp, &mut a);
        dense_apply_banded_impl(&g, s, 1, &m, &inp, &mut b);
        assert_eq!(bits(&a), bits(&b));
        // Phase passes (odd run lengths included: c = 5).
        for conj in [false, true] {
            diag_apply(&g, s, &m[..5], conj, &inp, &mut a);
            diag_apply_impl(&g, s, &m[..5], conj, &inp, &mut b, false);
            assert_eq!(bits(&a), bits(&b), "diag_apply s={s} conj={conj}");
        }
        a.copy_from_slice(&inp);
        b.copy_from_slice(&inp);
        diag_scale(&g, s, &m[..5], &mut a);
        diag_scale_impl(&g, s, &m[..5], &mut b, false);
        assert_eq!(bits(&a), bits(&b), "diag_scale s={s}");
    }
}

/// The triangular loss kernel, forward and adjoint, on each mode's (ket, bra) axes of one-
/// and two-mode density matrices, equals the sector kernel on the same superoperator blocks
/// (random real values wherever a loss map can be nonzero, `(m, n) <- (m + l, n + l)`), and
/// its AVX2 build equals its portable body bit for bit.
#[test]
fn loss_kernel_matches_the_sector_kernel() {
    let mut r = ChaCha8Rng::seed_from_u64(23);
    for (c, modes) in [(5usize, 2usize), (4, 1), (7, 2), (1, 1)] {
        let t = SectorTable::new(c, true);
        let mut s = vec![C::new(0.0, 0.0); t.data_len];
        for l in 0..c {
            for m in 0..c - l {
                for n in 0..c - l {
                    let i = t.index((m, n), (m + l, n + l)).unwrap();
                    s[i] = C::new(r.random::<f64>() - 0.5, 0.0);
                }
            }
        }
        let mut coef = vec![C::new(0.0, 0.0); loss_prepared_len(c)];
        loss_prepare(&t, &s, &mut coef);
        let g = Geometry::new(c, 2 * modes);
        let inp = rnd(&mut r, g.len);
        let mut scratch = vec![C::new(0.0, 0.0); sector_scratch_len(c) + t.data_len];
        for k in 0..modes {
            let offs = SectorOffsets::new(&g, k, modes + k, &t);
            let (sa, sb) = (offs.stride_a, offs.stride_b);
            for adjoint in [false, true] {
                let mut want = vec![C::new(0.0, 0.0); g.len];
                if adjoint {
                    sector_adjoint(&t, &offs, &s, false, &inp, &mut want, &mut scratch);
                } else {
                    sector_apply(&t, &offs, &s, false, &inp, &mut want, &mut scratch);
                }
                let mut got = vec![C::new(0.0, 0.0); g.len];
                loss_apply(c, sa, sb, &coef, adjoint, &inp, &mut got);
                close(&got, &want);
                let mut base = vec![C::new(0.0, 0.0); g.len];
                super::loss::loss_apply_impl(c, sa, sb, &coef, adjoint, &inp, &mut base);
                assert_eq!(bits(&got), bits(&base));
            }
        }
    }
}
