//! `cvc check`: every error and lint of each file in one run (ariadne reports or JSON lines),
//! a one-line summary per clean file, and the exit code (0 clean, 1 errors, 2 denied warnings).

use super::{options, DialectArg, Format, NoiseArgs};
use cvc::diag::render;
use std::io::IsTerminal;
use std::path::PathBuf;

/// Arguments of `cvc check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// `human` (ariadne reports) or `json` (one object per diagnostic per line).
    #[arg(long, value_enum, default_value = "human")]
    pub format: Format,
    /// Override the dialect the file extension picks.
    #[arg(long, value_enum)]
    pub dialect: Option<DialectArg>,
    /// Exit 2 when there are warnings (and no errors).
    #[arg(long)]
    pub deny_warnings: bool,
    /// Refuse programs whose state (cutoff^modes * 16 bytes) exceeds this.
    #[arg(long, default_value_t = cvc::sema::lints::DEFAULT_MAX_STATE_BYTES)]
    pub max_state_bytes: u64,
    /// Also run each clean file at its initial parameters over a grid of inputs and warn
    /// (W0011) when the state loses more than 1% of its norm to the cutoff.
    #[arg(long)]
    pub simulate: bool,
    /// Seed of the ChaCha8 generator that draws params from their `~ init` (--simulate).
    #[arg(long, default_value_t = 0)]
    pub init_seed: u64,
    /// With any of these, also list the channels the noise model inserts (human format).
    #[command(flatten)]
    pub noise: NoiseArgs,
}

/// `cvc check`: returns the exit code.
pub fn check_command(a: &CheckArgs) -> i32 {
    let opts = options(a.dialect, a.max_state_bytes);
    let color = render::use_color(std::io::stderr().is_terminal());
    let (mut errors, mut warnings) = (false, false);
    for f in &a.files {
        let mut c = cvc::check(f, &opts);
        // Only a file without errors has a program to run; the lint is a warning like
        // the others, so it goes through the same renderers and --deny-warnings.
        if let (true, Some(p)) = (a.simulate, &c.program) {
            let ds =
                cvc::exec::norm_lint::norm_lint(p, a.init_seed, c.target_span, a.max_state_bytes);
            c.diagnostics.extend(ds);
        }
        print_diags(&c, a.format, color);
        errors |= c.has_errors();
        warnings |= c.has_warnings();
        if let (Format::Human, Some(s)) = (a.format, c.summary()) {
            let nw = c.diagnostics.len();
            let w = if nw == 0 {
                String::new()
            } else {
                format!(" ({nw} warning{})", if nw == 1 { "" } else { "s" })
            };
            println!("{}: ok{w}: {s}", f.display());
            if let Some(p) = &c.program {
                print_noise(&a.noise, p, &c.sources);
            }
        }
    }
    if errors {
        1
    } else if warnings && a.deny_warnings {
        2
    } else {
        0
    }
}

/// Every diagnostic of `c`: JSON lines on stdout, or ariadne reports on stderr.
fn print_diags(c: &cvc::Checked, format: Format, color: bool) {
    match format {
        Format::Json => {
            for d in &c.diagnostics {
                println!("{}", render::render_json(d, &c.sources));
            }
        }
        Format::Human => eprint!(
            "{}",
            render::render_all(&c.diagnostics, &c.sources, color, render::MAX_RENDERED)
        ),
    }
}

/// One line per channel the noise flags insert into `program`: the channel, and the op it
/// follows with its source line (`cvc lower` with the same flags lists the whole program).
fn print_noise(
    noise: &NoiseArgs,
    program: &cvc::ir::program::Program,
    sources: &cvc::source::SourceMap,
) {
    let mut model = cvc::ir::noise::NoiseModel::default();
    noise.apply(&mut model);
    if model.is_noiseless() {
        return;
    }
    let noisy = noise.apply_or_exit(program.clone());
    let inserted: Vec<_> = noisy.ops.iter().filter(|o| o.inserted.is_some()).collect();
    println!("  noise: {} channel(s) inserted", inserted.len());
    for op in inserted {
        let Some(ins) = op.inserted else { continue };
        let args: Vec<String> = op
            .args
            .iter()
            .map(|a| match a {
                cvc::ir::program::Arg::Value(cvc::ir::program::Value::Float(x)) => format!("{x}"),
                _ => "?".into(),
            })
            .collect();
        let after = match ins.after {
            Some(i) => {
                let o = &noisy.ops[i];
                let line = sources
                    .get(o.span.file)
                    .map(|f| format!("{}:{}", f.name, f.line_col(o.span.start as usize).0))
                    .unwrap_or_default();
                format!("after op {i} {} ({line})", o.name)
            }
            None => "at the start".into(),
        };
        println!(
            "    {}({}) | {:?}  {}: {after}",
            op.name,
            args.join(", "),
            op.modes,
            ins.cause.label()
        );
    }
}
