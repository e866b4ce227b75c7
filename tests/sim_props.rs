//! Physical invariants and derivative checks of the Fock simulator: photon-number
//! conservation of passive gates, unitarity where truncation does not bite, adjoint
//! identities, finite-difference checks of every gate derivative, channels keeping trace and
//! positivity, and homodyne sampling against the exact mean.
#![allow(clippy::needless_range_loop)]

use cvc::sim::apply::{re_dot, Which};
use cvc::sim::dm::{self, apply_gate};
use cvc::sim::gates::composite;
use cvc::sim::linalg::sym_eigen;
use cvc::sim::observe;
use cvc::sim::sample::HomodyneSampler;
use cvc::sim::Structure;
use cvc::sim::{DensityMatrix, Gate, Ket, Simulator};
use num_complex::Complex64 as C;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_vec(rng: &mut ChaCha8Rng, n: usize) -> Vec<C> {
    (0..n)
        .map(|_| C::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5))
        .collect()
}

fn inner(a: &[C], b: &[C]) -> C {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// Every unitary primitive registered in the catalogue (`cvc::sim::gates::catalogue`) that
/// is a row of the gate table, its real arguments `p, q, p, ..` in the row's order: a newly
/// registered primitive is checked here without an edit.
fn all_gates(p: f64, q: f64) -> Vec<Gate> {
    let gates: Vec<Gate> = cvc::sim::gates::catalogue::PRIMITIVES
        .iter()
        .filter(|d| !d.preparation)
        .filter_map(|d| cvc::sema::gates::lookup(d.name))
        .map(|row| {
            let args: Vec<f64> = (0..row.params.len())
                .map(|k| if k % 2 == 0 { p } else { q })
                .collect();
            Gate::from_name(row.name, &args).unwrap()
        })
        .collect();
    assert!(gates.len() >= 9, "the catalogue lost its primitives");
    gates
}

fn with_params(g: &Gate, v: &[f64]) -> Gate {
    Gate::from_name(g.name(), v).unwrap()
}

fn total_photons(k: &Ket, n0: usize, n1: usize) -> usize {
    let _ = k;
    n0 + n1
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// Passive gates never move amplitude between total-photon sectors, and are unitary on
    /// the sectors N < cutoff (which truncation does not touch).
    #[test]
    fn passive_gates_conserve_photon_number(theta in -3.0f64..3.0, phi in -3.0f64..3.0, seed in 0u64..1000) {
        let c = 7;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sim = Simulator::new(c);
        for g in [Gate::from_name("BSgate", &[theta, phi]).unwrap(), Gate::from_name("MZgate", &[theta, phi]).unwrap(), Gate::from_name("CKgate", &[theta]).unwrap()] {
            let mut k = Ket::from_amps(2, c, random_vec(&mut rng, c * c)).unwrap();
            let before = k.clone();
            sim.apply(&mut k, &g, &[0, 1], Which::U).unwrap();
            for big_n in 0..(2 * c - 1) {
                let pn = |s: &Ket| -> f64 {
                    (0..c).flat_map(|a| (0..c).map(move |b| (a, b)))
                        .filter(|&(a, b)| total_photons(s, a, b) == big_n)
                        .map(|(a, b)| s.amps[a * c + b].norm_sqr()).sum()
                };
                if big_n < c {
                    prop_assert!((pn(&k) - pn(&before)).abs() < 1e-12, "{g:?} sector {big_n}");
                } else {
                    prop_assert!(pn(&k) <= pn(&before) + 1e-12, "{g:?} sector {big_n} grew");
                }
            }
        }
    }

    /// <g, U psi> = <U^H g, psi> for every gate structure, one- and two-mode, any axes.
    #[test]
    fn adjoint_application_is_the_adjoint(p in -0.8f64..0.8, q in -3.0f64..3.0, seed in 0u64..1000) {
        let c = 5;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sim = Simulator::new(c);
        for g in all_gates(p, q) {
            let modes: &[usize] = if g.num_modes() == 2 { &[2, 0] } else { &[1] };
            let psi = Ket::from_amps(3, c, random_vec(&mut rng, c * c * c)).unwrap();
            let gv = Ket::from_amps(3, c, random_vec(&mut rng, c * c * c)).unwrap();
            let mut up = psi.clone();
            sim.apply(&mut up, &g, modes, Which::U).unwrap();
            let mut uhg = gv.clone();
            sim.apply(&mut uhg, &g, modes, Which::Adjoint).unwrap();
            let a = inner(&gv.amps, &up.amps);
            let b = inner(&uhg.amps, &psi.amps);
            prop_assert!((a - b).norm() < 1e-11, "{g:?}: {a} vs {b}");
        }
    }

    /// dU/dparam from d_matrix against central differences of matrix(), for every gate and
    /// parameter, through the contraction used by the reverse pass.
    #[test]
    fn gate_derivatives_match_finite_differences(p in -0.7f64..0.7, q in -3.0f64..3.0, seed in 0u64..1000) {
        let c = 6;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sim = Simulator::new(c);
        for g in all_gates(p, q) {
            let modes: &[usize] = if g.num_modes() == 2 { &[1, 0] } else { &[0] };
            let psi = random_vec(&mut rng, c * c);
            let gv = random_vec(&mut rng, c * c);
            let st = g.structure();
            let n = sim.len_of(st);
            let mut cb = vec![C::default(); n];
            sim.contract(st, &gv, &psi, 2, modes, &mut cb).unwrap();
            let (_, d) = sim.d_matrix(&g);
            let d: Vec<Vec<C>> = d.iter().map(|x| x.to_vec()).collect();
            let params = g.args().to_vec();
            for (k, dk) in d.iter().enumerate().take(params.len()) {
                let analytic = re_dot(dk, &cb);
                let h = 1e-5;
                let eval = |delta: f64, sim: &mut Simulator| {
                    let mut v = params.clone();
                    v[k] += delta;
                    let gk = with_params(&g, &v);
                    let mut out = psi.clone();
                    let m = sim.matrix(&gk).to_vec();
                    sim.apply_matrix(&mut out, 2, st, &m, modes, Which::U).unwrap();
                    inner(&gv, &out).re
                };
                let fd = (eval(h, &mut sim) - eval(-h, &mut sim)) / (2.0 * h);
                prop_assert!((analytic - fd).abs() < 1e-7 * (1.0 + fd.abs()), "{g:?} d/dp{k}: {analytic} vs {fd}");
            }
        }
    }
}

/// Dgate and Sgate at a large cutoff are unitary on the low-photon block.
#[test]
fn nonpassive_gates_unitary_where_truncation_does_not_bite() {
    let c = 60;
    let mut sim = Simulator::new(c);
    for g in [
        Gate::from_name("Dgate", &[0.7, 0.3]).unwrap(),
        Gate::from_name("Sgate", &[0.4, -1.1]).unwrap(),
    ] {
        let u = sim.matrix(&g).to_vec();
        for m in 0..8 {
            for n in 0..8 {
                let s: C = (0..c).map(|k| u[k * c + m].conj() * u[k * c + n]).sum();
                let want = if m == n { 1.0 } else { 0.0 };
                assert!((s - want).norm() < 1e-10, "{g:?} ({m},{n}) {s}");
            }
        }
    }
    // S2gate on the two-mode block with few photons
    let c = 24;
    let mut sim = Simulator::new(c);
    let mut k = Ket::vacuum(2, c).unwrap();
    k.amps[0] = C::new(0.0, 0.0);
    k.amps[c + 2] = C::new(0.6, 0.0); // |1,2>
    k.amps[2 * c] = C::new(0.0, 0.8); // |2,0>
    sim.apply(
        &mut k,
        &Gate::from_name("S2gate", &[0.3, 0.5]).unwrap(),
        &[0, 1],
        Which::U,
    )
    .unwrap();
    assert!((k.norm_sqr() - 1.0).abs() < 1e-10, "{}", k.norm_sqr());
}

/// Composite gates: the chain-rule derivatives of the decompositions against central
/// differences of the composed ket.
#[test]
fn composite_gate_derivatives_match_finite_differences() {
    let c = 8;
    let mut sim = Simulator::new(c);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for name in ["Xgate", "Zgate", "Pgate", "CXgate", "CZgate"] {
        for s in [-0.6, 0.35] {
            let nm = composite::num_modes(name).unwrap();
            let modes: Vec<usize> = if nm == 2 { vec![0, 1] } else { vec![1] };
            let psi = random_vec(&mut rng, c * c);
            let gv = random_vec(&mut rng, c * c);
            let run = |s: f64, sim: &mut Simulator| -> Vec<Vec<C>> {
                // states before each step, and the final one
                let d = composite::decompose(name, &[s]).unwrap().unwrap();
                let mut k = Ket::from_amps(2, c, psi.clone()).unwrap();
                let mut v = vec![k.amps.clone()];
                for st in d.as_slice() {
                    let m: Vec<usize> = st.modes[..st.gate.num_modes()]
                        .iter()
                        .map(|&i| modes[i])
                        .collect();
                    sim.apply(&mut k, &st.gate, &m, Which::U).unwrap();
                    v.push(k.amps.clone());
                }
                v
            };
            // reverse pass
            let states = run(s, &mut sim);
            let d = composite::decompose(name, &[s]).unwrap().unwrap();
            let mut g = gv.clone();
            let mut grad = 0.0;
            for (i, st) in d.as_slice().iter().enumerate().rev() {
                let m: Vec<usize> = st.modes[..st.gate.num_modes()]
                    .iter()
                    .map(|&k| modes[k])
                    .collect();
                let stc = st.gate.structure();
                let mut cb = vec![C::default(); sim.len_of(stc)];
                sim.contract(stc, &g, &states[i], 2, &m, &mut cb).unwrap();
                let (u, dm) = sim.d_matrix(&st.gate);
                let u = u.to_vec();
                for (k, dk) in dm.iter().enumerate() {
                    if !dk.is_empty() {
                        grad += st.dparams[k] * re_dot(dk, &cb);
                    }
                }
                sim.apply_matrix(&mut g, 2, stc, &u, &m, Which::Adjoint)
                    .unwrap();
            }
            let h = 1e-5;
            let f = |s: f64, sim: &mut Simulator| inner(&gv, run(s, sim).last().unwrap()).re;
            let fd = (f(s + h, &mut sim) - f(s - h, &mut sim)) / (2.0 * h);
            assert!((grad - fd).abs() < 1e-7, "{name}({s}): {grad} vs {fd}");
        }
    }
}

fn random_dm(rng: &mut ChaCha8Rng, modes: usize, c: usize, kets: usize) -> DensityMatrix {
    let n = c.pow(modes as u32);
    let mut d = DensityMatrix::vacuum(modes, c).unwrap();
    d.data.fill(C::default());
    for _ in 0..kets {
        // weight towards low photon numbers so the state fits the cutoff
        let v: Vec<C> = random_vec(rng, n)
            .into_iter()
            .enumerate()
            .map(|(i, z)| z * (-(i as f64) * 0.3 / modes as f64).exp())
            .collect();
        let nrm: f64 = v.iter().map(|z| z.norm_sqr()).sum::<f64>() * kets as f64;
        for i in 0..n {
            for j in 0..n {
                d.data[i * n + j] += v[i] * v[j].conj() / nrm;
            }
        }
    }
    d
}

fn min_eigenvalue(d: &DensityMatrix) -> f64 {
    // Hermitian H = A + iB  ->  real symmetric [[A, -B], [B, A]] with the same eigenvalues (doubled)
    let n = d.dim();
    let mut m = vec![0.0; 4 * n * n];
    for i in 0..n {
        for j in 0..n {
            let z = d.data[i * n + j];
            m[i * 2 * n + j] = z.re;
            m[(i + n) * 2 * n + j + n] = z.re;
            m[i * 2 * n + j + n] = -z.im;
            m[(i + n) * 2 * n + j] = z.im;
        }
    }
    let (vals, _) = sym_eigen(2 * n, &m);
    vals.into_iter().fold(f64::INFINITY, f64::min)
}

/// LossChannel keeps the trace exactly (it only lowers photon numbers) and positivity;
/// ThermalLossChannel keeps positivity and does not increase the trace; both are identity at
/// T = 1; the loss derivative and adjoint are consistent.
#[test]
fn channels_keep_trace_and_positivity() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (modes, c) in [(1, 8), (2, 4)] {
        let rho = random_dm(&mut rng, modes, c, 3);
        let tr0 = rho.trace();
        assert!(min_eigenvalue(&rho) > -1e-12);
        for t in [0.0, 0.3, 0.85, 1.0] {
            let mut a = rho.clone();
            dm::loss(&mut a, modes - 1, t).unwrap();
            assert!(
                (a.trace() - tr0).abs() < 1e-12,
                "loss T={t}: trace {} vs {tr0}",
                a.trace()
            );
            assert!(min_eigenvalue(&a) > -1e-12, "loss T={t} not positive");
            if t == 1.0 {
                let diff = a
                    .data
                    .iter()
                    .zip(&rho.data)
                    .map(|(x, y)| (x - y).norm())
                    .fold(0.0, f64::max);
                assert!(diff < 1e-14);
            }
            for nbar in [0.0, 0.4] {
                let mut b = rho.clone();
                dm::thermal_loss(&mut b, 0, t, nbar).unwrap();
                assert!(b.trace() <= tr0 + 1e-12, "thermal loss raised the trace");
                assert!(
                    min_eigenvalue(&b) > -1e-12,
                    "thermal loss T={t} nbar={nbar} not positive"
                );
                if nbar == 0.0 {
                    let mut a0 = rho.clone();
                    dm::loss(&mut a0, 0, t).unwrap();
                    let diff = a0
                        .data
                        .iter()
                        .zip(&b.data)
                        .map(|(x, y)| (x - y).norm())
                        .fold(0.0, f64::max);
                    assert!(
                        diff < 1e-12,
                        "thermal loss with nbar=0 differs from loss by {diff}"
                    );
                }
            }
        }
        // d/dT against central differences; adjoint identity Re<G, N(rho)> = Re<N*(G), rho>
        let t = 0.6;
        let mut d = vec![C::default(); rho.data.len()];
        dm::d_loss(&rho, 0, t, &mut d).unwrap();
        let h = 1e-6;
        let (mut p, mut m) = (rho.clone(), rho.clone());
        dm::loss(&mut p, 0, t + h).unwrap();
        dm::loss(&mut m, 0, t - h).unwrap();
        for k in 0..d.len() {
            let fd = (p.data[k] - m.data[k]) / (2.0 * h);
            assert!((fd - d[k]).norm() < 1e-7, "d_loss at {k}: {} vs {fd}", d[k]);
        }
        let g = random_dm(&mut rng, modes, c, 2);
        let mut nr = rho.clone();
        dm::loss(&mut nr, 0, t).unwrap();
        let mut ng = g.clone();
        dm::loss_adjoint(&mut ng, 0, t).unwrap();
        let a = inner(&g.data, &nr.data);
        let b = inner(&ng.data, &rho.data);
        assert!((a - b).norm() < 1e-12, "{a} vs {b}");
    }
}

/// Gates on a density matrix agree with |U psi><U psi|, and the mixed-state observables with
/// the pure ones.
#[test]
fn density_matrix_gates_match_kets() {
    let c = 5;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut sim = Simulator::new(c);
    for g in all_gates(0.4, 1.3) {
        let modes: &[usize] = if g.num_modes() == 2 { &[1, 0] } else { &[1] };
        let mut k = Ket::from_amps(2, c, random_vec(&mut rng, c * c)).unwrap();
        let mut d = k.to_dm().unwrap();
        sim.apply(&mut k, &g, modes, Which::U).unwrap();
        apply_gate(&mut sim, &mut d, &g, modes, Which::U).unwrap();
        let want = k.to_dm().unwrap();
        let diff = d
            .data
            .iter()
            .zip(&want.data)
            .map(|(x, y)| (x - y).norm())
            .fold(0.0, f64::max);
        assert!(diff < 1e-12, "{g:?}: {diff}");
        for m in 0..2 {
            let a = observe::mode_stats(&k, m);
            let b = observe::mode_stats_dm(&d, m);
            assert!((a.var_x - b.var_x).abs() < 1e-12 && (a.mean_p - b.mean_p).abs() < 1e-12);
        }
        // the adjoint map U^H rho U undoes U rho U^H on the unitary part: check the identity
        // Re Tr(G^H U rho U^H) = Re Tr((U^H G U)^H rho)
        let rho = random_dm(&mut rng, 2, c, 2);
        let gm = random_dm(&mut rng, 2, c, 2);
        let mut urho = rho.clone();
        apply_gate(&mut sim, &mut urho, &g, modes, Which::U).unwrap();
        let mut ugu = gm.clone();
        apply_gate(&mut sim, &mut ugu, &g, modes, Which::Adjoint).unwrap();
        let a = inner(&gm.data, &urho.data);
        let b = inner(&ugu.data, &rho.data);
        assert!((a - b).norm() < 1e-12, "{g:?} adjoint map: {a} vs {b}");
    }
}

/// State gradients of observables against finite differences of the observable along a
/// random direction: dL = 2 Re <g, dpsi>.
#[test]
fn observable_state_gradients_match_finite_differences() {
    use cvc::ir::program::{Observable, ObservableKind, Stat};
    let c = 6;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let psi = Ket::from_amps(2, c, random_vec(&mut rng, c * c)).unwrap();
    let dir = random_vec(&mut rng, c * c);
    let mut sc = observe::ObsScratch::default();
    let mut ws = cvc::sim::apply::Workspace::new();
    let kinds = [
        ObservableKind::X(0),
        ObservableKind::P(1),
        ObservableKind::Quad(1, 0.7),
        ObservableKind::N(0),
        ObservableKind::Norm,
    ];
    for kind in kinds {
        for stat in [Stat::Mean, Stat::Var] {
            if kind == ObservableKind::Norm && stat == Stat::Var {
                continue;
            }
            let obs = Observable { stat, kind };
            let mut g = vec![C::default(); c * c];
            observe::grad_expectation(&psi, &obs, &mut g, &mut sc, &mut ws);
            let analytic = 2.0 * inner(&g, &dir).re;
            let h = 1e-6;
            let at = |e: f64, sc: &mut observe::ObsScratch| {
                let amps = psi.amps.iter().zip(&dir).map(|(a, d)| a + d * e).collect();
                observe::expectation(&Ket::from_amps(2, c, amps).unwrap(), &obs, sc)
            };
            let fd = (at(h, &mut sc) - at(-h, &mut sc)) / (2.0 * h);
            assert!(
                (analytic - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "{obs:?}: {analytic} vs {fd}"
            );
            // the density-matrix version gives the same value
            let d = psi.to_dm().unwrap();
            let v = observe::expectation_dm(&d, &obs, &mut sc);
            assert!((v - at(0.0, &mut sc)).abs() < 1e-10);
        }
    }
}

/// Homodyne sample means lie within 5 standard errors of the exact (normalised) mean, and
/// the sampled distribution's second moment matches the exact one.
#[test]
fn homodyne_sampling_matches_exact_moments() {
    let c = 14;
    let mut sim = Simulator::new(c);
    let mut k = Ket::vacuum(1, c).unwrap();
    sim.apply(
        &mut k,
        &Gate::from_name("Sgate", &[0.4, 0.3]).unwrap(),
        &[0],
        Which::U,
    )
    .unwrap();
    sim.apply(
        &mut k,
        &Gate::from_name("Dgate", &[0.6, 1.0]).unwrap(),
        &[0],
        Which::U,
    )
    .unwrap();
    sim.apply(
        &mut k,
        &Gate::from_name("Kgate", &[0.2]).unwrap(),
        &[0],
        Which::U,
    )
    .unwrap();
    let mut rho = vec![C::default(); c * c];
    observe::reduced_dm_ket(&k, 0, &mut rho);
    let tr = k.norm_sqr();
    let mut sampler = HomodyneSampler::new(c, 4096);
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for phi in [0.0, std::f64::consts::FRAC_PI_2, 0.9] {
        use cvc::ir::program::{Observable, ObservableKind, Stat};
        let mut sc = observe::ObsScratch::default();
        let mean = observe::expectation(
            &k,
            &Observable {
                stat: Stat::Mean,
                kind: ObservableKind::Quad(0, phi),
            },
            &mut sc,
        ) / tr;
        let var = observe::expectation(
            &k,
            &Observable {
                stat: Stat::Var,
                kind: ObservableKind::Quad(0, phi),
            },
            &mut sc,
        );
        let second = (var + mean * mean * tr * tr) / tr; // <x^2>/tr
        let t = sampler.prepare(&rho, phi).unwrap();
        assert!((t - tr).abs() < 1e-9, "grid integral {t} vs trace {tr}");
        let shots = 20000;
        let xs: Vec<f64> = (0..shots).map(|_| sampler.draw(&mut rng)).collect();
        let m = xs.iter().sum::<f64>() / shots as f64;
        let m2 = xs.iter().map(|x| x * x).sum::<f64>() / shots as f64;
        let sd = (second - mean * mean).sqrt();
        assert!(
            (m - mean).abs() < 5.0 * sd / (shots as f64).sqrt(),
            "phi={phi}: {m} vs {mean}"
        );
        assert!(
            (m2 - second).abs() < 0.05 * second,
            "phi={phi}: {m2} vs {second}"
        );
        // same seed, same estimate
        let mut r1 = ChaCha8Rng::seed_from_u64(9);
        let mut r2 = ChaCha8Rng::seed_from_u64(9);
        assert_eq!(
            sampler.mean_estimate(50, &mut r1),
            sampler.mean_estimate(50, &mut r2)
        );
    }
}

/// The size guard refuses before allocating.
#[test]
fn oversized_states_are_refused() {
    assert!(Ket::vacuum_limited(10, 16, 1 << 20).is_err());
    assert!(Ket::vacuum(64, 16).is_err()); // overflows usize
    assert!(DensityMatrix::vacuum_limited(4, 16, 1 << 30).is_err());
    assert!(Ket::vacuum_limited(2, 16, 1 << 20).is_ok());
    let _ = Structure::Dense1;
}

/// The pure runner and the mixed runner agree on a program with composite gates.
#[test]
fn ket_and_density_matrix_runners_agree() {
    use cvc::sim::dm::{run_dm, SimOp};
    use cvc::sim::{run_ops, OpSpec};
    let spec = [
        ("Squeezed", vec![0.3, 0.1], vec![0]),
        ("Coherent", vec![0.4, -0.5], vec![1]),
        ("Pgate", vec![0.3], vec![0]),
        ("CXgate", vec![0.7], vec![1, 0]),
        ("CZgate", vec![-0.4], vec![0, 1]),
        ("Xgate", vec![0.2], vec![1]),
        ("Zgate", vec![-0.3], vec![0]),
        ("Fouriergate", vec![], vec![1]),
        ("CKgate", vec![0.3], vec![0, 1]),
    ];
    let ops: Vec<OpSpec> = spec
        .iter()
        .map(|(n, p, m)| OpSpec {
            name: n.to_string(),
            params: p.clone(),
            modes: m.clone(),
        })
        .collect();
    let dops: Vec<SimOp> = spec
        .iter()
        .map(|(n, p, m)| SimOp {
            name: n.to_string(),
            params: p.clone(),
            array: None,
            modes: m.clone(),
        })
        .collect();
    let k = run_ops(&ops, 2, 9).unwrap();
    let d = run_dm(&dops, 2, 9).unwrap();
    let want = k.to_dm().unwrap();
    let diff = d
        .data
        .iter()
        .zip(&want.data)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max);
    assert!(diff < 1e-12, "{diff}");
}
