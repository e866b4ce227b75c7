//! The `cvc` command line: parses arguments, calls the library, prints, exits 0/1/2.
//! The only place that knows about clap, terminals and exit codes.

use clap::{Parser, Subcommand};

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
    /// Train a circuit as the actor of a PPO agent on CartPole.
    Train,
    /// Learning-curve figures (SVG + PNG) and summary tables from `cvc train` run directories.
    Report(cvc::report::cli::ReportArgs),
    /// Draw a circuit: quantikz-style SVG, or text for the terminal.
    Draw(cvc::report::cli::DrawArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Train => {
            eprintln!("cvc train: training is not implemented yet");
            std::process::exit(1);
        }
        Command::Report(a) => std::process::exit(cvc::report::cli::report_main(&a)),
        Command::Draw(a) => std::process::exit(cvc::report::cli::draw_main(&a)),
    }
}
