//! Using the executor from Rust: compile the paper's policy circuit, bind parameters, evaluate
//! the policy logits for a CartPole observation and get their exact gradient (reverse mode),
//! then a minibatch; finally time the calls.
//!
//! `cargo run --release --example policy_gradient [circuits/cartpole_single.cv] [iterations]`

use cvc::exec::{Circuit, CompileOptions};
use cvc::ir::params::init_params;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "circuits/cartpole_single.cv".to_string());
    let iters: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(2000);

    // Front end: file -> IR Program (diagnostics on error).
    let program = cvc::compile(std::path::Path::new(&path), &cvc::Options::default())
        .map_err(|d| anyhow::anyhow!("{} error(s), first: {:?}", d.len(), d.first()))?;
    // Executor: Program -> Circuit; all buffers are allocated here.
    let mut circuit = Circuit::compile(&program, &CompileOptions::default())?;
    let theta = init_params(&program, 7);
    circuit.bind_params(&theta)?; // builds every input-independent gate matrix once

    let n_out = circuit.output_len();
    let obs = vec![0.05; circuit.input_count()];
    let mut logits = vec![0.0; n_out];
    circuit.eval(&obs, &mut logits)?;
    println!(
        "{path}: {} params, logits {logits:?}",
        circuit.param_count()
    );

    // d(logits[0] - logits[1]) / d theta by one reverse pass.
    let mut cot = vec![0.0; n_out];
    cot[0] = 1.0;
    if n_out > 1 {
        cot[1] = -1.0;
    }
    let mut grad = vec![0.0; circuit.param_count()];
    circuit.eval_vjp(&obs, &cot, &mut logits, &mut grad, None)?;
    let active = circuit.active_param_mask();
    let l2: f64 = theta
        .iter()
        .zip(active)
        .filter(|(_, a)| **a)
        .map(|(t, _)| t * t)
        .sum();
    println!(
        "gradient norm {:.6}, L2 of the {} active params {l2:.6}",
        grad.iter().map(|g| g * g).sum::<f64>().sqrt(),
        active.iter().filter(|a| **a).count()
    );

    // A minibatch of 8 observations sharing the bound work.
    let xs: Vec<f64> = (0..8 * circuit.input_count())
        .map(|i| 0.01 * i as f64)
        .collect();
    let mut outs = vec![0.0; 8 * n_out];
    circuit.eval_batch(&xs, &mut outs)?;

    let t = Instant::now();
    for _ in 0..iters {
        circuit.eval(&obs, &mut logits)?;
    }
    let fwd = t.elapsed().as_secs_f64() / iters as f64;
    let t = Instant::now();
    for _ in 0..iters {
        circuit.eval_vjp(&obs, &cot, &mut logits, &mut grad, None)?;
    }
    let bwd = t.elapsed().as_secs_f64() / iters as f64;
    println!(
        "forward {:.1} us, forward+grad {:.1} us (mean of {iters})",
        fwd * 1e6,
        bwd * 1e6
    );
    Ok(())
}
