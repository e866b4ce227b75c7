//! Criterion benchmarks of noisy circuits: the paper's re-uploading circuit
//! (`circuits/cartpole_reupload.cv`, what `cvc train` runs by default) pure, with detector
//! efficiency 0.9 (moment maps, the state stays a ket), with loss 0.05 after every layer and
//! after every gate (density matrix), at cutoffs 10 and 16; forward and forward + gradient.
//!
//! `cargo bench --bench noise -- <filter>`; figures in docs/noise.md ("Cost").

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use cvc::exec::{Circuit, CompileOptions};
use cvc::ir::noise::{apply, LossPer, NoiseModel};
use cvc::ir::params::init_params;
use cvc::ir::program::Program;
use std::hint::black_box;
use std::time::Duration;

const REUPLOAD: &str = include_str!("../circuits/cartpole_reupload.cv");

fn program(noise: &NoiseModel) -> Program {
    let c = cvc::check_source("cartpole_reupload.cv", REUPLOAD, &cvc::Options::default());
    let p = match c.program {
        Some(p) => p,
        None => panic!("cartpole_reupload.cv: {:?}", c.diagnostics),
    };
    match apply(&p, noise) {
        Ok(p) => p,
        Err(e) => panic!("noise: {e}"),
    }
}

fn compiled(prog: &Program, cutoff: usize) -> Circuit {
    let opts = CompileOptions {
        cutoff: Some(cutoff),
        ..CompileOptions::default()
    };
    let mut circ = match Circuit::compile(prog, &opts) {
        Ok(c) => c,
        Err(e) => panic!("compile: {e}"),
    };
    if let Err(e) = circ.bind_params(&init_params(prog, 0)) {
        panic!("bind: {e}");
    }
    circ
}

fn noise(c: &mut Criterion) {
    let models = [
        ("pure", NoiseModel::default()),
        (
            "detector_0.9",
            NoiseModel {
                detector_efficiency: 0.9,
                ..NoiseModel::default()
            },
        ),
        (
            "loss_0.05_layer",
            NoiseModel {
                loss: 0.05,
                loss_per: LossPer::Layer,
                ..NoiseModel::default()
            },
        ),
        (
            "loss_0.05_gate",
            NoiseModel {
                loss: 0.05,
                loss_per: LossPer::Gate,
                ..NoiseModel::default()
            },
        ),
    ];
    let x = [0.3, -0.8];
    let mut g = c.benchmark_group("noise");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for cutoff in [10, 16] {
        for (name, model) in &models {
            let prog = program(model);
            let mut circ = compiled(&prog, cutoff);
            let n_out = circ.output_len();
            let (mut out, cot) = (vec![0.0; n_out], vec![1.0; n_out]);
            let mut grad = vec![0.0; circ.param_count()];
            let id = format!("{name}/c{cutoff}");
            g.bench_function(BenchmarkId::new("forward", &id), |b| {
                b.iter(|| circ.eval(black_box(&x), &mut out))
            });
            g.bench_function(BenchmarkId::new("forward_grad", &id), |b| {
                b.iter(|| circ.eval_vjp(black_box(&x), &cot, &mut out, &mut grad, None))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, noise);
criterion_main!(benches);
