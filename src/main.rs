//! The `cvc` command line: parses arguments, calls the library, prints, exits 0/1/2.
//! The only place that knows about clap, terminals and exit codes.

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
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Human,
    Json,
}

#[derive(Clone, Copy, ValueEnum)]
enum DialectArg {
    Xbb,
    Cv,
}

#[derive(Subcommand)]
enum Command {
    /// Train a circuit as the actor of a PPO agent on CartPole.
    Train,
    /// Check circuit files: every error and lint in one run.
    Check {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// `human` (ariadne reports) or `json` (one object per diagnostic per line).
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        /// Override the dialect the file extension picks.
        #[arg(long, value_enum)]
        dialect: Option<DialectArg>,
        /// Exit 2 when there are warnings (and no errors).
        #[arg(long)]
        deny_warnings: bool,
        /// Refuse programs whose state (cutoff^modes * 16 bytes) exceeds this.
        #[arg(long, default_value_t = cvc::sema::lints::DEFAULT_MAX_STATE_BYTES)]
        max_state_bytes: u64,
    },
    /// Lower a circuit to the flat IR and print it.
    Lower {
        file: PathBuf,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        #[arg(long, value_enum)]
        dialect: Option<DialectArg>,
        #[arg(long, default_value_t = cvc::sema::lints::DEFAULT_MAX_STATE_BYTES)]
        max_state_bytes: u64,
    },
}

fn options(dialect: Option<DialectArg>, max_state_bytes: u64) -> cvc::Options {
    cvc::Options {
        dialect: dialect.map(|d| match d {
            DialectArg::Xbb => cvc::Dialect::Xbb,
            DialectArg::Cv => cvc::Dialect::Cv,
        }),
        max_state_bytes,
    }
}

fn print_diags(c: &cvc::Checked, format: Format, color: bool) {
    for d in &c.diagnostics {
        match format {
            Format::Json => println!("{}", render::render_json(d, &c.sources)),
            Format::Human => eprint!("{}", render::render(d, &c.sources, color)),
        }
    }
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Train => {
            eprintln!("cvc train: training is not implemented yet");
            std::process::exit(1);
        }
        Command::Check {
            files,
            format,
            dialect,
            deny_warnings,
            max_state_bytes,
        } => {
            let opts = options(dialect, max_state_bytes);
            let color = render::use_color(std::io::stderr().is_terminal());
            let (mut errors, mut warnings) = (false, false);
            for f in &files {
                let c = cvc::check(f, &opts);
                print_diags(&c, format, color);
                errors |= c.has_errors();
                warnings |= c.has_warnings();
                if let (Format::Human, Some(s)) = (format, c.summary()) {
                    let nw = c.diagnostics.len();
                    let w = if nw == 0 {
                        String::new()
                    } else {
                        format!(" ({nw} warning{})", if nw == 1 { "" } else { "s" })
                    };
                    println!("{}: ok{w}: {s}", f.display());
                }
            }
            std::process::exit(if errors {
                1
            } else if warnings && deny_warnings {
                2
            } else {
                0
            });
        }
        Command::Lower {
            file,
            format,
            dialect,
            max_state_bytes,
        } => {
            let c = cvc::check(&file, &options(dialect, max_state_bytes));
            let color = render::use_color(std::io::stderr().is_terminal());
            // lowering output goes to stdout; diagnostics to stderr
            for d in &c.diagnostics {
                eprint!("{}", render::render(d, &c.sources, color));
            }
            match &c.program {
                Some(p) => {
                    match format {
                        Format::Json => println!(
                            "{}",
                            serde_json::to_string_pretty(&cvc::ir::lower::program_json(p))?
                        ),
                        Format::Human => print!("{}", cvc::ir::lower::program_text(p)),
                    }
                    Ok(())
                }
                None => std::process::exit(1),
            }
        }
    }
}
