//! Command-line arguments and entry points of `cvc report` and `cvc draw` (main.rs only
//! dispatches here, so the subcommands stay out of other areas' lines of main.rs).

use super::{draw, report, run::Filter};
use crate::diag::render;
use clap::{Args, ValueEnum};
use std::io::IsTerminal;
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

#[derive(Args, Debug)]
pub struct DrawArgs {
    /// The circuit file (.cv or .xbb).
    pub file: PathBuf,
    /// Default: `svg` when `--out` ends in `.svg`, else `txt`.
    #[arg(long, value_enum)]
    pub format: Option<DrawFormat>,
    /// Write here instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DrawFormat {
    /// Quantikz-style SVG.
    Svg,
    /// Box-drawing text for the terminal.
    Txt,
}

/// `cvc report`: prints the summary tables, lists the files written; returns the exit code.
pub fn report_main(args: &ReportArgs) -> i32 {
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

/// `cvc draw`: 0 on success, 1 if the file does not compile or the drawing cannot be written
/// (errors rendered as `cvc check` does).
pub fn draw_main(args: &DrawArgs) -> i32 {
    let checked = crate::check(&args.file, &crate::Options::default());
    let color = render::use_color(std::io::stderr().is_terminal());
    let prog = match &checked.program {
        Some(p) => p,
        None => {
            for d in checked.diagnostics.iter().filter(|d| d.is_error()) {
                eprint!("{}", render::render(d, &checked.sources, color));
            }
            return 1;
        }
    };
    let is_svg_path = args
        .out
        .as_ref()
        .and_then(|p| p.extension())
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let format = args.format.unwrap_or(if is_svg_path {
        DrawFormat::Svg
    } else {
        DrawFormat::Txt
    });
    let drawing = match format {
        DrawFormat::Svg => draw::to_svg(prog),
        DrawFormat::Txt => draw::to_text(prog),
    };
    match &args.out {
        Some(path) => match std::fs::write(path, drawing) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("cvc draw: {}: {e}", path.display());
                1
            }
        },
        None => {
            print!("{drawing}");
            0
        }
    }
}
