//! Criterion benchmarks of the executor on the paper's two ansatzes at cutoff 16: forward
//! (params bound), forward + gradient (VJP), and batches of 8 of each.

use criterion::{criterion_group, criterion_main, Criterion};
use cvc::exec::build::paper_program;
use cvc::exec::{Circuit, CompileOptions};
use std::hint::black_box;

const FIXTURE: &str = include_str!("../tests/fixtures/exec/paper_circuit.json");

fn bench(c: &mut Criterion) {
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
        let Ok(mut circ) = Circuit::compile(&prog, &CompileOptions::default()) else {
            panic!("compile")
        };
        if circ.bind_params(&params).is_err() {
            panic!("bind");
        }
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

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
