//! The shot-limited policy gradient's error against the exact one as the shot count grows
//! (the table in docs/noise.md): `cargo run --release --example shot_bias`.

use cvc::rl::circuit_policy::compile_source;
use cvc::rl::shot_bias::gradient_bias;

const NAME: &str = "tests/fixtures/shots/bias_policy.cv";
const CIRCUIT: &str = include_str!("../tests/fixtures/shots/bias_policy.cv");

fn main() -> Result<(), String> {
    let program = compile_source(NAME, CIRCUIT)?;
    let (obs, action, seed, reps) = ([0.3, -0.8], 0, 3, 400);
    let shots = [10, 100, 1000, 10000];
    let (_, rows) = gradient_bias(&program, None, &obs, action, seed, &shots, reps)?;
    println!(
        "{NAME}, params from --init-seed {seed}, s = {obs:?}, a = {action}, {reps} repetitions"
    );
    println!();
    println!("| shots N | abs error of the mean | standard error | error / standard error | error x sqrt(N) |");
    println!("|---:|---:|---:|---:|---:|");
    for r in &rows {
        println!(
            "| {} | {:.3e} | {:.3e} | {:.2} | {:.3} |",
            r.shots,
            r.error,
            r.std_error,
            r.error / r.std_error,
            r.error * (r.shots as f64).sqrt()
        );
    }
    if let Some(r) = rows.first() {
        println!();
        println!("|g| (exact) = {:.4}", r.exact_norm);
    }
    Ok(())
}
