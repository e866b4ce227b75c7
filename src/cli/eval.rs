//! `cvc eval`: replays the policy stored in a training checkpoint and prints its returns.

use std::path::PathBuf;

/// Arguments of `cvc eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    pub checkpoint: PathBuf,
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Take the most probable action instead of sampling.
    #[arg(long)]
    pub greedy: bool,
    /// Seed of the resets (and of the action sampling).
    #[arg(long, default_value_t = 12345)]
    pub seed: u64,
}

/// `cvc eval`: one line per episode, then the mean return.
pub fn eval_command(a: &EvalArgs) -> anyhow::Result<()> {
    let r = cvc::rl::train::eval(&a.checkpoint, a.episodes, a.greedy, a.seed)?;
    for (i, ret) in r.returns.iter().enumerate() {
        println!("episode {}: return {}", i + 1, ret);
    }
    let mean = r.returns.iter().sum::<f64>() / r.returns.len().max(1) as f64;
    println!("mean return {mean:.2} over {} episodes", r.returns.len());
    Ok(())
}
