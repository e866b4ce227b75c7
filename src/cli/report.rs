//! `cvc report`: learning-curve figures and summary tables of training runs; prints the
//! Markdown summary and lists the files written.

use clap::{Args, ValueEnum};
use cvc::report::{report, run::Filter};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// Run directories written by `cvc train` (summary.json, agent_NNN/episodes.csv).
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
    let filter = match args.filter {
        ReportFilter::Paper => Filter::PAPER,
        ReportFilter::None => Filter::None,
    };
    match report(&args.runs, &args.out, filter, args.window as usize) {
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
    }
}
