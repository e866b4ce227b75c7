//! Criterion benchmarks of the Fock simulator at cutoff 16: the paper circuit's forward pass
//! (both ansatzes) and each gate's matrix construction and application on a 2-mode state.

use criterion::{criterion_group, criterion_main, Criterion};
use cvc::sim::apply::Which;
use cvc::sim::{Gate, Ket, Simulator};
use num_complex::Complex64 as C;
use std::hint::black_box;
use std::time::Duration;

const CUTOFF: usize = 16;

/// The paper's 2-mode policy circuit (see tests/fixtures/sim/paper_circuit.json):
/// Sgate(0.5, 0) on both modes; Dgate(x_k, pi/2) encoding (once, or before every layer when
/// re-uploading); 3 layers of BS, D, D, R, R, BS, S, S, R, R, K, K.
fn paper_ops(reupload: bool, theta: &[f64], x: &[f64; 2]) -> Vec<(Gate, Vec<usize>)> {
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut ops = vec![
        (Gate::from_name("Sgate", &[0.5, 0.0]).unwrap(), vec![0]),
        (Gate::from_name("Sgate", &[0.5, 0.0]).unwrap(), vec![1]),
    ];
    let mut t = theta.iter().copied();
    let mut nx = || t.next().unwrap_or(0.1);
    for layer in 0..3 {
        if layer == 0 || reupload {
            for (k, &xk) in x.iter().enumerate() {
                ops.push((Gate::from_name("Dgate", &[xk, half_pi]).unwrap(), vec![k]));
            }
        }
        // Two halves: BSgate, then Dgate (first half) or Sgate (second) and Rgate on each mode.
        for half in 0..2 {
            ops.push((
                Gate::from_name("BSgate", &[nx(), nx()]).unwrap(),
                vec![0, 1],
            ));
            for k in 0..2 {
                let (r, phi) = (nx(), nx());
                let g = if half == 0 {
                    Gate::from_name("Dgate", &[r, phi]).unwrap()
                } else {
                    Gate::from_name("Sgate", &[r, phi]).unwrap()
                };
                ops.push((g, vec![k]));
            }
            for k in 0..2 {
                ops.push((Gate::from_name("Rgate", &[nx()]).unwrap(), vec![k]));
            }
        }
        for k in 0..2 {
            ops.push((Gate::from_name("Kgate", &[nx()]).unwrap(), vec![k]));
        }
    }
    ops
}

fn params() -> Vec<f64> {
    // deterministic pseudo-random parameters in the paper's ranges
    (0..54)
        .map(|i| 0.3 * ((i as f64 * 1.618_033_988_7).fract() - 0.5))
        .collect()
}

fn bench_forward(c: &mut Criterion) {
    let theta = params();
    let x = [0.4, -0.7];
    for (name, re) in [("single", false), ("reupload", true)] {
        let ops = paper_ops(re, &theta, &x);
        let mut sim = Simulator::new(CUTOFF);
        let mut ket = Ket::vacuum(2, CUTOFF).unwrap();
        c.bench_function(&format!("paper_forward_{name}_c16"), |b| {
            b.iter(|| {
                ket.amps.fill(C::new(0.0, 0.0));
                ket.amps[0] = C::new(1.0, 0.0);
                for (g, m) in &ops {
                    sim.apply(&mut ket, g, m, Which::U).unwrap();
                }
                black_box(ket.amps[1])
            })
        });
    }
}

fn bench_gates(c: &mut Criterion) {
    let gates = [
        (
            "Dgate",
            Gate::from_name("Dgate", &[0.3, 0.7]).unwrap(),
            vec![0],
        ),
        (
            "Sgate",
            Gate::from_name("Sgate", &[0.3, 0.7]).unwrap(),
            vec![0],
        ),
        ("Rgate", Gate::from_name("Rgate", &[0.7]).unwrap(), vec![0]),
        ("Kgate", Gate::from_name("Kgate", &[0.2]).unwrap(), vec![0]),
        ("Vgate", Gate::from_name("Vgate", &[0.2]).unwrap(), vec![0]),
        (
            "BSgate",
            Gate::from_name("BSgate", &[0.4, 0.7]).unwrap(),
            vec![0, 1],
        ),
        (
            "S2gate",
            Gate::from_name("S2gate", &[0.3, 0.7]).unwrap(),
            vec![0, 1],
        ),
        (
            "MZgate",
            Gate::from_name("MZgate", &[0.4, 0.7]).unwrap(),
            vec![0, 1],
        ),
        (
            "CKgate",
            Gate::from_name("CKgate", &[0.2]).unwrap(),
            vec![0, 1],
        ),
    ];
    let mut sim = Simulator::new(CUTOFF);
    let mut ket = Ket::vacuum(2, CUTOFF).unwrap();
    for (i, a) in ket.amps.iter_mut().enumerate() {
        *a = C::new((i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()) * 0.05;
    }
    for (name, g, modes) in gates.iter() {
        c.bench_function(&format!("{name}_matrix_c16"), |b| {
            b.iter(|| black_box(sim.matrix(black_box(g))[1]))
        });
        c.bench_function(&format!("{name}_d_matrix_c16"), |b| {
            b.iter(|| black_box(sim.d_matrix(black_box(g)).0[1]))
        });
        let s = g.structure();
        let m = sim.matrix(g).to_vec();
        let init = ket.amps.clone();
        // each iteration restarts from the same state (repeated truncated gates would decay it
        // into denormals), so the times include one 4 KiB copy
        c.bench_function(&format!("{name}_apply_c16_2modes"), |b| {
            b.iter(|| {
                ket.amps.copy_from_slice(&init);
                sim.apply_matrix(&mut ket.amps, 2, s, &m, modes, Which::U)
                    .unwrap();
                black_box(ket.amps[3])
            })
        });
        // the adjoint (reverse pass) on the same state
        c.bench_function(&format!("{name}_apply_adjoint_c16_2modes"), |b| {
            b.iter(|| {
                ket.amps.copy_from_slice(&init);
                sim.apply_matrix(&mut ket.amps, 2, s, &m, modes, Which::Adjoint)
                    .unwrap();
                black_box(ket.amps[3])
            })
        });
    }
}

// Short runs (about a minute for the whole file): 40-odd functions of microseconds each.
criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = bench_forward, bench_gates
}
criterion_main!(benches);
