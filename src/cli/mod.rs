//! The command line's grammar: the `cvc` parser, its subcommands, and the arguments and
//! helpers they share (output format, dialect, the circuit file). One module per command.

pub mod bench;
pub mod check;
pub mod draw;
pub mod eval;
pub mod fmt;
pub mod lower;
pub mod lsp;
pub mod report;
pub mod run;
pub mod train;

use clap::{Parser, Subcommand, ValueEnum};
use cvc::diag::render;
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "cvc",
    version,
    about = "Compile, simulate and train photonic quantum circuits"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Simulate a circuit: its outputs, per-mode <x>, <p>, <n>, variances and the norm.
    Run(run::RunArgs),
    /// As `run`, plus the Jacobian of every output with respect to every param (reverse mode).
    Grad(run::RunArgs),
    /// Time forward, forward + gradient and a batch of forward + gradients (params from `~ init`).
    Bench(bench::BenchArgs),
    /// Train a circuit (or a classical MLP) as the actor of PPO agents on a gymnasium environment.
    Train(Box<train::TrainArgs>),
    /// Learning-curve figures and summary tables of training runs.
    Report(report::ReportArgs),
    /// Draw a circuit: quantikz-style SVG, or text for the terminal.
    Draw(draw::DrawArgs),
    /// Replay the policy stored in a training checkpoint.
    Eval(eval::EvalArgs),
    /// Check circuit files: every error and lint in one run.
    Check(check::CheckArgs),
    /// Lower a circuit to the flat IR and print it.
    Lower(lower::LowerArgs),
    /// Format circuit files in place (canonical layout; `-` formats standard input).
    Fmt(fmt::FmtArgs),
    /// Run the language server on standard input/output (LSP 3.17).
    Lsp,
}

/// How a command prints its result.
#[derive(Clone, Copy, ValueEnum)]
pub enum Format {
    Human,
    Json,
}

/// The `--dialect` flag: overrides the one the file extension picks.
#[derive(Clone, Copy, ValueEnum)]
pub enum DialectArg {
    Xbb,
    Cv,
}

/// The circuit file and how to compile it (`cvc run`, `cvc grad`, `cvc bench`).
#[derive(clap::Args)]
pub struct CircuitArgs {
    pub file: PathBuf,
    /// Overrides the file's `cutoff_dim`.
    #[arg(long)]
    pub cutoff: Option<usize>,
    #[arg(long, value_enum, default_value = "human")]
    pub format: Format,
    #[arg(long, value_enum)]
    pub dialect: Option<DialectArg>,
    /// Refuse circuits whose buffers (kept states, matrices) exceed this many bytes.
    #[arg(long, default_value_t = 1 << 30)]
    pub max_bytes: usize,
}

/// The library's compile options from the `--dialect` and size-limit flags.
pub fn options(dialect: Option<DialectArg>, max_state_bytes: u64) -> cvc::Options {
    cvc::Options {
        dialect: dialect.map(|d| match d {
            DialectArg::Xbb => cvc::Dialect::Xbb,
            DialectArg::Cv => cvc::Dialect::Cv,
        }),
        max_state_bytes,
    }
}

/// The file's IR; on errors in the file, renders them (as `cvc check` does) and exits 1.
pub fn compile_or_exit(a: &CircuitArgs) -> cvc::ir::program::Program {
    let color = render::use_color(std::io::stderr().is_terminal());
    let c = cvc::check(&a.file, &options(a.dialect, a.max_bytes as u64));
    for d in c.diagnostics.iter().filter(|d| d.is_error()) {
        eprint!("{}", render::render(d, &c.sources, color));
    }
    match c.program {
        Some(p) => p,
        None => std::process::exit(1),
    }
}
