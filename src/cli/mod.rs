//! The command line's grammar: the `cvc` parser, its subcommands, and the arguments and
//! helpers they share (output format, dialect, the circuit file). One module per command.

pub mod bench;
pub mod check;
pub mod draw;
pub mod env;
pub mod eval;
pub mod export;
pub mod fmt;
pub mod lower;
pub mod lsp;
pub mod report;
pub mod run;
pub mod sweep;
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
    /// Learning-curve figures and summary tables of training runs (or of a sweep directory).
    Report(report::ReportArgs),
    /// Grids of training runs (circuits x environments x settings x seeds) on this machine's
    /// cores or a Ray cluster: plan, run, status, merge.
    Sweep(sweep::SweepArgs),
    /// Draw a circuit: quantikz-style SVG, or text for the terminal.
    Draw(draw::DrawArgs),
    /// Replay the policy stored in a training checkpoint.
    Eval(eval::EvalArgs),
    /// Replay actions on an environment from a seeded reset: one JSON line per reset and step.
    Env(env::EnvArgs),
    /// Check circuit files: every error and lint in one run.
    Check(check::CheckArgs),
    /// Write a circuit as Blackbird 0.5 that Strawberry Fields 0.23 runs to cvc's numbers.
    Export(export::ExportArgs),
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
    /// `sf`: composite gates as Strawberry Fields 0.23 decomposes them (truncated between
    /// factors); `exact`: the exact operators, truncated once (docs/language.md).
    #[arg(long, value_enum, default_value = "sf")]
    pub operators: OperatorsArg,
    #[command(flatten)]
    pub noise: NoiseArgs,
}

/// `--operators`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum OperatorsArg {
    Sf,
    Exact,
}

impl From<OperatorsArg> for cvc::exec::Operators {
    fn from(o: OperatorsArg) -> Self {
        match o {
            OperatorsArg::Sf => cvc::exec::Operators::Sf,
            OperatorsArg::Exact => cvc::exec::Operators::Exact,
        }
    }
}

/// `--loss-per`: where `--loss` applies.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LossPerArg {
    /// After every gate, on the gate's modes.
    Gate,
    /// After every layer (outermost loop iteration or top-level def expansion), on all modes.
    Layer,
}

/// The noise model's channel settings (docs/noise.md), shared by the commands that compile a
/// circuit; each overrides the model it is applied to.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct NoiseArgs {
    /// Fraction of a mode's energy lost per gate or per layer (`LossChannel(1 - LOSS)`).
    #[arg(long)]
    pub loss: Option<f64>,
    /// Where --loss applies (default: layer).
    #[arg(long, value_enum)]
    pub loss_per: Option<LossPerArg>,
    /// Detector efficiency: `LossChannel(ETA)` on every observed mode at the end.
    #[arg(long, value_name = "ETA")]
    pub detector_efficiency: Option<f64>,
    /// Mean photon number of the loss bath (ThermalLossChannel instead of LossChannel).
    #[arg(long)]
    pub thermal_n: Option<f64>,
}

impl NoiseArgs {
    /// `model` with every given flag applied.
    pub fn apply(&self, model: &mut cvc::ir::noise::NoiseModel) {
        if let Some(v) = self.loss {
            model.loss = v;
        }
        if let Some(p) = self.loss_per {
            model.loss_per = match p {
                LossPerArg::Gate => cvc::ir::noise::LossPer::Gate,
                LossPerArg::Layer => cvc::ir::noise::LossPer::Layer,
            };
        }
        if let Some(v) = self.detector_efficiency {
            model.detector_efficiency = v;
        }
        if let Some(v) = self.thermal_n {
            model.thermal_n = v;
        }
    }

    /// `program` with the flags' channels inserted; exits 1 on a setting out of range.
    pub fn apply_or_exit(&self, program: cvc::ir::program::Program) -> cvc::ir::program::Program {
        let mut model = cvc::ir::noise::NoiseModel::default();
        self.apply(&mut model);
        if model.is_noiseless() {
            return program;
        }
        match cvc::ir::noise::apply(&program, &model) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
    }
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
    compile_with_sources_or_exit(a).0
}

/// [`compile_or_exit`], keeping the sources for diagnostics found later at run time.
pub fn compile_with_sources_or_exit(
    a: &CircuitArgs,
) -> (cvc::ir::program::Program, cvc::source::SourceMap) {
    let color = render::use_color(std::io::stderr().is_terminal());
    let c = cvc::check(&a.file, &options(a.dialect, a.max_bytes as u64));
    let errors: Vec<_> = c
        .diagnostics
        .iter()
        .filter(|d| d.is_error())
        .cloned()
        .collect();
    eprint!(
        "{}",
        render::render_all(&errors, &c.sources, color, render::MAX_RENDERED)
    );
    match c.program {
        Some(p) => (a.noise.apply_or_exit(p), c.sources),
        None => std::process::exit(1),
    }
}
