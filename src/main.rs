//! The `cvc` command line: parses arguments, calls the library, prints, exits 0/1/2.
//! The only place that knows about clap, terminals and exit codes.

use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "cvc",
    version,
    about = "Compile, simulate and train photonic quantum circuits"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a circuit (or a classical MLP) as the actor of PPO agents on CartPole.
    Train(Box<cvc::rl::config::TrainArgs>),
    /// Replay the policy stored in a training checkpoint.
    Eval {
        checkpoint: PathBuf,
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Take the most probable action instead of sampling.
        #[arg(long)]
        greedy: bool,
        /// Seed of the resets (and of the action sampling).
        #[arg(long, default_value_t = 12345)]
        seed: u64,
    },
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Train(args) => {
            use cvc::rl::train;
            let (cfg, run) = match &args.resume {
                Some(dir) => {
                    if args.config.is_some() {
                        anyhow::bail!("--resume takes the run's own config.toml; drop --config");
                    }
                    let mut cfg = train::load_run_config(dir)?;
                    args.apply(&mut cfg);
                    (cfg, dir.clone())
                }
                None => (
                    args.resolve().map_err(anyhow::Error::msg)?,
                    args.out.clone(),
                ),
            };
            let bars = train::BarProgress::new(
                cfg.agents,
                cfg.episodes,
                !args.no_progress && std::io::stderr().is_terminal(),
            );
            let opts = train::RunOptions {
                jobs: args.jobs,
                interrupt_after: None,
            };
            let summary = match &args.resume {
                Some(_) => train::resume(&cfg, &run, &opts, &bars)?,
                None => train::train(&cfg, &run, &opts, &bars)?,
            };
            let kept: Vec<_> = summary.agents_summary.iter().filter(|a| a.kept).collect();
            let n = kept.len().max(1) as f64;
            let ma = kept.iter().map(|a| a.final_ma20).sum::<f64>() / n;
            let cpu = kept.iter().map(|a| a.cpu_s).sum::<f64>() / n;
            println!(
                "{}: {} agents ({} kept) x {} episodes; mean final MA20 {:.1}; mean CPU {:.2} s/agent",
                run.display(),
                summary.agents,
                kept.len(),
                summary.episodes,
                ma,
                cpu
            );
        }
        Command::Eval {
            checkpoint,
            episodes,
            greedy,
            seed,
        } => {
            let r = cvc::rl::train::eval(&checkpoint, episodes, greedy, seed)?;
            for (i, ret) in r.returns.iter().enumerate() {
                println!("episode {}: return {}", i + 1, ret);
            }
            let mean = r.returns.iter().sum::<f64>() / r.returns.len().max(1) as f64;
            println!("mean return {mean:.2} over {} episodes", r.returns.len());
        }
    }
    Ok(())
}
