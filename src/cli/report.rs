//! `cvc report`: learning-curve figures and summary tables of training runs, or the merged
//! table and per-cell figures of a sweep directory; prints the Markdown and lists the files
//! written.

use clap::{Args, ValueEnum};
use cvc::report::{report, run::Filter};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// Run directories written by `cvc train` (summary.json, agent_NNN/episodes.csv), or one
    /// sweep directory (trials.jsonl: its merged table, as `cvc sweep merge`).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where to write the figures (SVG + PNG) and summary.md.
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// Moving-average window in episodes.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    pub window: u64,
    /// Which agents enter the figures and tables.
    #[arg(long, value_enum, default_value_t = ReportFilter::Paper)]
    pub filter: ReportFilter,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ReportFilter {
    /// The paper's: drop agents above 100 at episode 1 or below 100 at episode 500.
    Paper,
    /// Keep every agent.
    None,
}

/// `cvc report`: prints the summary tables, lists the files written; returns the exit code.
pub fn report_command(args: &ReportArgs) -> i32 {
    if let [dir] = args.runs.as_slice() {
        if cvc::sweep::plan::is_sweep_dir(dir) {
            return match cvc::sweep::merge::merge(dir, &args.out, true) {
                Ok(r) => {
                    print!("{}", r.markdown);
                    for f in &r.files {
                        eprintln!("wrote {}", f.display());
                    }
                    0
                }
                Err(e) => {
                    eprintln!("cvc report: {e}");
                    1
                }
            };
        }
    }
    let filter = match args.filter {
        ReportFilter::Paper => Filter::PAPER,
        ReportFilter::None => Filter::None,
    };
    match report(&args.runs, &args.out, filter, args.window as usize) {
        Ok(r) => {
            for dir in &args.runs {
                for w in partial_run_warnings(dir) {
                    eprintln!("warning: {w}");
                }
            }
            print!("{}", r.markdown);
            for f in &r.files {
                eprintln!("wrote {}", f.display());
            }
            0
        }
        Err(e) => {
            eprintln!("cvc report: {e}");
            1
        }
    }
}

/// What makes `dir` a partial run (it is still reported, from the rows it has): no
/// `summary.json` (training did not finish), fewer agents than it names, or an agent with
/// fewer episodes than it names.
fn partial_run_warnings(dir: &std::path::Path) -> Vec<String> {
    let Ok(run) = cvc::report::run::load_run(dir) else {
        return Vec::new();
    };
    let d = dir.display();
    let resume = format!("continue it with `cvc train --resume {d}`");
    let mut out = Vec::new();
    if !dir.join("summary.json").exists() {
        out.push(format!(
            "{d} has no summary.json: the run did not finish ({resume}); reporting the \
             episodes it has"
        ));
        return out;
    }
    if let Some(n) = run.summary.agents.filter(|&n| n > run.agents.len()) {
        out.push(format!(
            "{d}: {} of its {n} agents have an episodes.csv",
            run.agents.len()
        ));
    }
    if let Some(e) = run.summary.episodes {
        for a in run.agents.iter().filter(|a| a.returns.len() < e) {
            out.push(format!(
                "{d}: agent {} has {} of the run's {e} episodes ({resume})",
                a.agent,
                a.returns.len()
            ));
        }
    }
    out
}
