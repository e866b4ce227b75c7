//! `cvc train`: resolves the configuration (flags, `--config`, or a run's own config on
//! `--resume`), trains with progress bars on a terminal, and prints a one-line summary.

use cvc::rl::config::TrainArgs;
use cvc::rl::train;
use std::io::IsTerminal;

/// `cvc train`: exit 1 on bad flags, an unreadable circuit or a refused checkpoint.
pub fn train_command(args: TrainArgs) -> anyhow::Result<()> {
    let (cfg, run) = match &args.resume {
        Some(dir) => {
            if args.config.is_some() {
                anyhow::bail!("--resume takes the run's own config.toml; drop --config");
            }
            let mut cfg = train::load_run_config(dir)?;
            args.apply(&mut cfg);
            (cfg, dir.clone())
        }
        None => {
            let cfg = args.resolve().map_err(anyhow::Error::msg)?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| train::fresh_run_dir(&cfg.label));
            (cfg, out)
        }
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
    Ok(())
}
