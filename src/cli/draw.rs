//! `cvc draw`: a circuit as a quantikz-style SVG or as box-drawing text, to a file or stdout.

use clap::{Args, ValueEnum};
use cvc::diag::render;
use cvc::report::draw;
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Args)]
pub struct DrawArgs {
    /// The circuit file (.cv or .xbb).
    pub file: PathBuf,
    /// Default: `svg` when `--out` ends in `.svg`, else `txt`.
    #[arg(long, value_enum)]
    pub format: Option<DrawFormat>,
    /// Write here instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub noise: super::NoiseArgs,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DrawFormat {
    /// Quantikz-style SVG.
    Svg,
    /// Box-drawing text for the terminal.
    Txt,
}

/// `cvc draw`: 0 on success, 1 if the file does not compile or the drawing cannot be written
/// (errors rendered as `cvc check` does).
pub fn draw_command(args: &DrawArgs) -> i32 {
    let checked = cvc::check(&args.file, &cvc::Options::default());
    let color = render::use_color(std::io::stderr().is_terminal());
    let noisy = checked.program.map(|p| args.noise.apply_or_exit(p));
    let prog = match &noisy {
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
