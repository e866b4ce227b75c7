//! Criterion benchmarks of the executor: the paper's two ansatzes at cutoff 16 (forward with
//! params bound, forward + gradient, batches of 8, bind_params), and how forward + gradient
//! scales with the cutoff (reupload circuit) and with the number of modes (a layer of
//! Dgate/Sgate/Kgate per mode and BSgates between neighbours, cutoff 8), and one training
//! step of the re-uploading policy with exact outputs and with 1000 shots per output.
//!
//! `cargo bench --bench circuit -- <filter>`; see docs/benchmarks_circuit.md.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use cvc::exec::build::paper_program;
use cvc::exec::{Circuit, CompileOptions};
use cvc::ir::params::init_params;
use cvc::ir::program::Program;
use std::hint::black_box;
use std::time::Duration;

const FIXTURE: &str = include_str!("../tests/fixtures/exec/paper_circuit.json");
const REUPLOAD: &str = include_str!("../circuits/cartpole_reupload.cv");

fn compiled(prog: &Program, cutoff: Option<usize>, params: &[f64]) -> Circuit {
    let opts = CompileOptions {
        cutoff,
        ..CompileOptions::default()
    };
    let mut circ = match Circuit::compile(prog, &opts) {
        Ok(c) => c,
        Err(e) => panic!("compile: {e}"),
    };
    if let Err(e) = circ.bind_params(params) {
        panic!("bind: {e}");
    }
    circ
}

fn program_from_source(name: &str, text: &str) -> Program {
    let c = cvc::check_source(name, text, &cvc::Options::default());
    match c.program {
        Some(p) => p,
        None => panic!("{name}: {:?}", c.diagnostics),
    }
}

/// `modes` modes: per mode Dgate(s[k], 0), Sgate(th[k, 0], 0), Kgate(th[k, 1]); then
/// BSgate(th[k, 2], th[k, 3]) on every neighbouring pair; outputs `<X_k>`.
fn modes_source(modes: usize) -> String {
    let mut s = format!(
        "name scaling{modes}\nversion 1.0\ntarget fock (cutoff_dim=8)\n\ninput s[{modes}]\n\
         param th[{modes}, 4] ~ normal(0.0, 0.3)\n\n"
    );
    for k in 0..modes {
        s += &format!(
            "Dgate(s[{k}], 0) | {k}\nSgate(th[{k}, 0], 0) | {k}\nKgate(th[{k}, 1]) | {k}\n"
        );
    }
    for k in 0..modes.saturating_sub(1) {
        s += &format!("BSgate(th[{k}, 2], th[{k}, 3]) | [{k}, {}]\n", k + 1);
    }
    let outs: Vec<String> = (0..modes).map(|k| format!("mean(X({k}))")).collect();
    s += &format!("\noutput y = [{}]\n", outs.join(", "));
    s
}

/// One forward + gradient of `circ` at a fixed input, cotangent 1 on every output.
fn bench_grad(b: &mut criterion::Bencher, circ: &mut Circuit, x: &[f64]) {
    let n_out = circ.output_len();
    let mut out = vec![0.0; n_out];
    let cot = vec![1.0; n_out];
    let mut grad = vec![0.0; circ.param_count()];
    b.iter(|| circ.eval_vjp(black_box(x), &cot, &mut out, &mut grad, None))
}

fn paper(c: &mut Criterion) {
    let fx: serde_json::Value = match serde_json::from_str(FIXTURE) {
        Ok(v) => v,
        Err(e) => panic!("fixture: {e}"),
    };
    let case = &fx["cases"][0];
    let params: Vec<f64> = case["params"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| v.as_f64())
        .collect();
    for variant in ["single", "reupload"] {
        let Some(prog) = paper_program(&fx["programs"][variant]["ops"], 54, 16) else {
            panic!("paper program")
        };
        let mut circ = compiled(&prog, None, &params);
        let n_out = circ.output_len();
        let x = [0.3, -0.7];
        let xs: Vec<f64> = (0..8)
            .flat_map(|i| [0.1 * i as f64, -0.05 * i as f64])
            .collect();
        let mut out = vec![0.0; n_out];
        let mut outs = vec![0.0; 8 * n_out];
        // Policy-like cotangent: d loss / d <P_0>, d <P_1>.
        let mut cot = vec![0.0; n_out];
        cot[2] = 1.0;
        cot[3] = -0.5;
        let cots: Vec<f64> = (0..8).flat_map(|_| cot.clone()).collect();
        let mut grad = vec![0.0; 54];
        c.bench_function(&format!("{variant}/forward"), |b| {
            b.iter(|| circ.eval(black_box(&x), &mut out))
        });
        c.bench_function(&format!("{variant}/forward+grad"), |b| {
            b.iter(|| circ.eval_vjp(black_box(&x), &cot, &mut out, &mut grad, None))
        });
        c.bench_function(&format!("{variant}/forward batch8"), |b| {
            b.iter(|| circ.eval_batch(black_box(&xs), &mut outs))
        });
        c.bench_function(&format!("{variant}/forward+grad batch8"), |b| {
            b.iter(|| circ.eval_vjp_batch(black_box(&xs), &cots, &mut outs, &mut grad, None))
        });
        c.bench_function(&format!("{variant}/bind_params"), |b| {
            b.iter(|| circ.bind_params(black_box(&params)))
        });
    }
}

fn scaling(c: &mut Criterion) {
    let prog = program_from_source("cartpole_reupload.cv", REUPLOAD);
    let theta = init_params(&prog, 7);
    let mut g = c.benchmark_group("scaling_cutoff/reupload forward+grad");
    for cutoff in [4, 8, 16, 24, 32, 40] {
        let mut circ = compiled(&prog, Some(cutoff), &theta);
        g.bench_with_input(BenchmarkId::from_parameter(cutoff), &cutoff, |b, _| {
            bench_grad(b, &mut circ, &[0.3, -0.7])
        });
    }
    g.finish();

    let mut g = c.benchmark_group("scaling_modes/layer c8 forward+grad");
    for modes in 1..=4 {
        let prog = program_from_source(&format!("scaling{modes}.cv"), &modes_source(modes));
        let theta = init_params(&prog, 7);
        let mut circ = compiled(&prog, None, &theta);
        let x: Vec<f64> = (0..modes).map(|k| 0.2 + 0.1 * k as f64).collect();
        g.bench_with_input(BenchmarkId::from_parameter(modes), &modes, |b, _| {
            bench_grad(b, &mut circ, &x)
        });
    }
    g.finish();
}

/// One PPO step's policy work on the re-uploading circuit at cutoff 16: the rollout's
/// evaluation and, per update epoch (4), a forward pass and its gradient; exact outputs
/// against 1000-shot estimates (docs/noise.md, Cost).
fn policy_step(c: &mut Criterion) {
    use cvc::rl::circuit_policy::{compile_source, CircuitPolicy, DEFAULT_CIRCUIT};
    use cvc::rl::policy::PolicyModel;
    use rand_chacha::rand_core::SeedableRng;
    let prog = compile_source("cartpole_reupload.cv", DEFAULT_CIRCUIT).expect("compiles");
    let obs = [0.03, -0.2];
    for shots in [0usize, 1000] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let ops = cvc::exec::Operators::parse("sf").expect("sf");
        let mut p = CircuitPolicy::new(
            &prog, "logits", "--logits", None, ops, 2, 2, shots, &mut rng,
        )
        .expect("policy");
        let mut grad = vec![0.0; p.num_params()];
        let (mut z, d) = ([0.0; 2], [0.5, -0.5]);
        let name = if shots == 0 {
            "policy step/exact".to_string()
        } else {
            format!("policy step/{shots} shots")
        };
        c.bench_function(&name, |b| {
            b.iter(|| {
                p.logits(black_box(&obs), &mut z);
                for _ in 0..4 {
                    p.logits_for_vjp(&obs, &mut z);
                    p.vjp_last(&obs, &d, &mut grad);
                }
                black_box(&grad);
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = paper, scaling, policy_step
}
criterion_main!(benches);
