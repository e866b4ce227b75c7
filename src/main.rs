//! The `cvc` command line: parses arguments, calls the library, prints, exits 0/1/2.
//! The only place that knows about clap, terminals and exit codes.

use clap::{Parser, Subcommand, ValueEnum};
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
    /// Train a circuit as the actor of a PPO agent on CartPole.
    Train,
    /// Learning-curve figures (SVG + PNG) and summary tables from `cvc train` run directories.
    Report {
        /// Run directories (each with summary.json and agent_NNN/episodes.csv).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Where to write the figures and summary.md.
        #[arg(long, default_value = "report")]
        out: PathBuf,
        /// Moving-average window in episodes.
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
        window: u64,
        /// Which agents enter the figures: the paper's protocol, or all.
        #[arg(long, value_enum, default_value_t = ReportFilter::Paper)]
        filter: ReportFilter,
    },
    /// Draw a circuit (quantikz-style SVG, or text for the terminal).
    Draw {
        /// The circuit file (.cv or .xbb).
        file: PathBuf,
        #[arg(long, value_enum, default_value_t = DrawFormat::Txt)]
        format: DrawFormat,
        /// Write here instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ReportFilter {
    /// Drop agents above 100 at episode 1 or below 100 at episode 500.
    Paper,
    None,
}

#[derive(Clone, Copy, ValueEnum)]
enum DrawFormat {
    Svg,
    Txt,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Train => {
            eprintln!("cvc train: training is not implemented yet");
            std::process::exit(1);
        }
        Command::Report {
            runs,
            out,
            window,
            filter,
        } => {
            let filter = match filter {
                ReportFilter::Paper => cvc::report::run::Filter::PAPER,
                ReportFilter::None => cvc::report::run::Filter::None,
            };
            match cvc::report::report(&runs, &out, filter, window as usize) {
                Ok(r) => {
                    print!("{}", r.markdown);
                    for f in &r.files {
                        eprintln!("wrote {}", f.display());
                    }
                }
                Err(e) => {
                    eprintln!("cvc report: {e}");
                    std::process::exit(1);
                }
            }
        }
        Command::Draw { file, format, out } => {
            let text = match std::fs::read_to_string(&file) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("cvc draw: {}: {e}", file.display());
                    std::process::exit(2);
                }
            };
            let prog = match load_program(&file, &text) {
                Ok(p) => p,
                Err(msg) => {
                    eprintln!("cvc draw: {msg}");
                    std::process::exit(1);
                }
            };
            let drawing = match format {
                DrawFormat::Svg => cvc::report::draw::to_svg(&prog),
                DrawFormat::Txt => cvc::report::draw::to_text(&prog),
            };
            match out {
                Some(path) => {
                    if let Err(e) = std::fs::write(&path, drawing) {
                        eprintln!("cvc draw: {}: {e}", path.display());
                        std::process::exit(1);
                    }
                }
                None => print!("{drawing}"),
            }
        }
    }
    Ok(())
}

/// Compiles a circuit file to the IR for drawing.
fn load_program(file: &std::path::Path, _text: &str) -> Result<cvc::ir::program::Program, String> {
    // The compiler front end (`cvc::compile`) lands on another branch; until it is merged
    // here, drawing a file cannot work and says so.
    Err(format!(
        "{}: the compiler front end is not available in this build",
        file.display()
    ))
}
