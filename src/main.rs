//! The `cvc` binary: parses the command line and dispatches to its command in `cli/`. Only
//! `main.rs` and `cli/` know about clap, terminals and exit codes.

mod cli;

use clap::Parser;
use cli::{Cli, Command};

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Run(a) => cli::run::run_command(a, false),
        Command::Grad(a) => cli::run::run_command(a, true),
        Command::Bench(a) => cli::bench::bench_command(a),
        Command::Train(a) => cli::train::train_command(*a),
        Command::Report(a) => std::process::exit(cli::report::report_command(&a)),
        Command::Sweep(a) => std::process::exit(cli::sweep::sweep_command(a)),
        Command::Draw(a) => std::process::exit(cli::draw::draw_command(&a)),
        Command::Eval(a) => cli::eval::eval_command(&a),
        Command::Env(a) => cli::env::env_command(&a),
        Command::Check(a) => std::process::exit(cli::check::check_command(&a)),
        Command::Lower(a) => cli::lower::lower_command(&a),
        Command::Export(a) => cli::export::export_command(&a),
        Command::Fmt(a) => std::process::exit(cli::fmt::fmt_command(&a)),
        Command::Lsp => cli::lsp::lsp_command(),
    }
}
