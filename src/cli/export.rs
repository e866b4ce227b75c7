//! `cvc export FILE --to xbb`: the circuit as Blackbird 0.5 for Strawberry Fields 0.23, with
//! params bound from a checkpoint (or their `~ init`) and inputs bound or left free.

use super::run::parse_assignment;
use super::{compile_or_exit, CircuitArgs, DialectArg, Format};
use anyhow::Context;
use clap::ValueEnum;
use cvc::ir::export::{to_blackbird, ExportError, ExportOptions};
use cvc::ir::params::{init_params, params_from_json};
use std::path::PathBuf;

/// The formats `cvc export` writes.
#[derive(Clone, Copy, ValueEnum)]
pub enum ExportFormat {
    /// Blackbird 0.5, as Strawberry Fields 0.23's `sf.load` reads it.
    Xbb,
}

/// Arguments of `cvc export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The circuit file (.cv or .xbb).
    pub file: PathBuf,
    #[arg(long, value_enum)]
    pub to: ExportFormat,
    /// Parameter values: `{"NAME": [flat values]}` or a training checkpoint.
    #[arg(long, value_name = "FILE.json")]
    pub params: Option<PathBuf>,
    /// Seed of the ChaCha8 generator that draws params from their `~ init` (without --params).
    #[arg(long, default_value_t = 0)]
    pub init_seed: u64,
    /// `NAME=v1,v2,...` (row-major) binds an input; an input not given stays a free Blackbird
    /// parameter `{NAME}` (`{NAME_i}` per element of an array) for SF's `bind`.
    #[arg(long = "input", value_name = "NAME=VALUES")]
    pub inputs: Vec<String>,
    /// Where to write (standard output without it).
    #[arg(short = 'o', long = "out")]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum)]
    pub dialect: Option<DialectArg>,
}

/// `cvc export`: exit 0 on success, 1 on errors in the file or the flags.
pub fn export_command(a: &ExportArgs) -> anyhow::Result<()> {
    let program = compile_or_exit(&CircuitArgs {
        file: a.file.clone(),
        cutoff: None,
        format: Format::Human,
        dialect: a.dialect,
        max_bytes: 1 << 30,
        // the writer keeps each gate as written; SF applies its own decompositions
        operators: super::OperatorsArg::Sf,
        noise: Default::default(),
    });
    let mut trained = Trained::default();
    let (params, origin) = match &a.params {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read `{}`", p.display()))?;
            let v = if text.contains("\"cvc-ppo-checkpoint\"") {
                let (v, t) = checkpoint_params(&program, p)?;
                trained = t;
                v
            } else {
                params_from_json(&program, &text)
                    .with_context(|| format!("params from `{}`", p.display()))?
            };
            (v, format!("bound from {}", p.display()))
        }
        None => (
            init_params(&program, a.init_seed),
            format!("drawn from their `~ init` with seed {}", a.init_seed),
        ),
    };
    let mut warnings = Vec::new();
    if trained.exact {
        // SF runs its own truncated decompositions of these, not the exact operators the
        // params were trained with.
        let mut names: Vec<&str> = program
            .ops
            .iter()
            .filter(|op| cvc::exec::exact::differs_from_sf(op))
            .map(|op| op.name.as_str())
            .collect();
        names.dedup();
        if !names.is_empty() {
            let w = format!(
                "the params were trained with `--operators exact`; Strawberry Fields runs its \
                 truncated decompositions of {} instead, so its numbers differ from the trained \
                 circuit's (`cvc run --operators sf` gives SF's)",
                names.join(", ")
            );
            eprintln!("warning: {w}");
            warnings.push(w);
        }
    }
    let mut inputs = Vec::new();
    for s in &a.inputs {
        inputs.push(parse_assignment(s).map_err(|e| anyhow::anyhow!("--input {s}: {e}"))?);
    }
    let opts = ExportOptions {
        params,
        inputs,
        params_origin: origin,
        cutoff: trained.cutoff,
        warnings,
    };
    let text = match to_blackbird(&program, &opts) {
        Ok(t) => t,
        Err(e @ ExportError::Unsupported { span, .. }) => {
            // the statement's place, from the sources the check loaded
            let c = cvc::check(&a.file, &super::options(a.dialect, 1 << 30));
            let place = c.sources.get(span.file).map(|f| {
                let (l, col) = f.line_col(span.start as usize);
                format!("{}:{l}:{col}: ", f.name)
            });
            anyhow::bail!("{}{e}", place.unwrap_or_default())
        }
        Err(e) => return Err(e.into()),
    };
    match &a.out {
        Some(p) => {
            std::fs::write(p, text).with_context(|| format!("cannot write `{}`", p.display()))?
        }
        None => print!("{text}"),
    }
    Ok(())
}

/// What a checkpoint's params were trained with that the exported file must say.
#[derive(Default)]
struct Trained {
    /// The run's `--cutoff` (None: the file's).
    cutoff: Option<usize>,
    /// The run used `--operators exact`.
    exact: bool,
}

/// The circuit's flat parameter vector stored in a training checkpoint (the actor's params),
/// and the run's cutoff and operators.
fn checkpoint_params(
    program: &cvc::ir::Program,
    path: &std::path::Path,
) -> anyhow::Result<(Vec<f64>, Trained)> {
    let st = cvc::rl::checkpoint::load(path)
        .with_context(|| format!("cannot load the checkpoint `{}`", path.display()))?;
    anyhow::ensure!(
        st.config.policy == "circuit",
        "`{}` holds a `{}` policy, not a circuit's params",
        path.display(),
        st.config.policy
    );
    anyhow::ensure!(
        st.actor_params.len() == program.param_count(),
        "`{}` holds {} actor params, the circuit has {}",
        path.display(),
        st.actor_params.len(),
        program.param_count()
    );
    let trained = Trained {
        cutoff: (st.config.cutoff != 0).then_some(st.config.cutoff),
        exact: st.config.operators == "exact",
    };
    Ok((st.actor_params, trained))
}
