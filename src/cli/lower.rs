//! `cvc lower`: the flat IR of a circuit on stdout (text or JSON), its diagnostics on stderr.

use super::{options, DialectArg, Format, NoiseArgs};
use cvc::diag::render;
use std::io::IsTerminal;
use std::path::PathBuf;

/// Arguments of `cvc lower`.
#[derive(clap::Args)]
pub struct LowerArgs {
    pub file: PathBuf,
    #[arg(long, value_enum, default_value = "human")]
    pub format: Format,
    #[arg(long, value_enum)]
    pub dialect: Option<DialectArg>,
    #[arg(long, default_value_t = cvc::sema::lints::DEFAULT_MAX_STATE_BYTES)]
    pub max_state_bytes: u64,
    #[command(flatten)]
    pub noise: NoiseArgs,
}

/// `cvc lower`: exit 1 when the file does not compile.
pub fn lower_command(a: &LowerArgs) -> anyhow::Result<()> {
    let c = cvc::check(&a.file, &options(a.dialect, a.max_state_bytes));
    let color = render::use_color(std::io::stderr().is_terminal());
    // lowering output goes to stdout; diagnostics to stderr
    eprint!(
        "{}",
        render::render_all(&c.diagnostics, &c.sources, color, render::MAX_RENDERED)
    );
    match c.program {
        Some(p) => {
            let p = &a.noise.apply_or_exit(p);
            match a.format {
                Format::Json => println!(
                    "{}",
                    serde_json::to_string_pretty(&cvc::ir::print::program_json(p))?
                ),
                Format::Human => print!("{}", cvc::ir::print::program_text(p)),
            }
            Ok(())
        }
        None => std::process::exit(1),
    }
}
