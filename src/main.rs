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

/// The circuit file and how to compile it (`cvc run`, `cvc grad`, `cvc bench`).
#[derive(clap::Args)]
struct CircuitArgs {
    file: PathBuf,
    /// Overrides the file's `cutoff_dim`.
    #[arg(long)]
    cutoff: Option<usize>,
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
    #[arg(long, value_enum)]
    dialect: Option<DialectArg>,
    /// Refuse circuits whose buffers (kept states, matrices) exceed this many bytes.
    #[arg(long, default_value_t = 1 << 30)]
    max_bytes: usize,
}

/// Arguments shared by `cvc run` and `cvc grad`.
#[derive(clap::Args)]
struct RunArgs {
    #[command(flatten)]
    circuit: CircuitArgs,
    /// `NAME=v1,v2,...` (row-major); inputs not given are 0.
    #[arg(long = "input", value_name = "NAME=VALUES")]
    inputs: Vec<String>,
    /// Parameter values: `{"NAME": [flat values]}` or a training checkpoint.
    #[arg(long, value_name = "FILE.json")]
    params: Option<PathBuf>,
    /// Seed of the ChaCha8 generator that draws params from their `~ init` (without --params).
    #[arg(long, default_value_t = 0)]
    init_seed: u64,
    /// Estimate outputs and mode statistics from N simulated measurement outcomes each
    /// (homodyne for quadratures, photon counting for N); the Jacobian stays exact.
    #[arg(long)]
    shots: Option<usize>,
    /// Seed of the generator the shots are drawn from.
    #[arg(long, default_value_t = 0)]
    shot_seed: u64,
    /// `NAME=v` for a free `{parameter}` of an .xbb file.
    #[arg(long = "bind", value_name = "NAME=VALUE")]
    binds: Vec<String>,
}

/// Arguments of `cvc bench`.
#[derive(clap::Args)]
struct BenchArgs {
    #[command(flatten)]
    circuit: CircuitArgs,
    /// Inputs per batched forward + gradient.
    #[arg(long, default_value_t = 8)]
    batch: usize,
    /// Timed samples per figure.
    #[arg(long, default_value_t = 50)]
    samples: usize,
    /// Seed of the params (`~ init`) and of the random inputs.
    #[arg(long, default_value_t = 0)]
    init_seed: u64,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a circuit: its outputs, per-mode <x>, <p>, <n>, variances and the norm.
    Run(RunArgs),
    /// As `run`, plus the Jacobian of every output with respect to every param (reverse mode).
    Grad(RunArgs),
    /// Time forward, forward + gradient and a batch of forward + gradients (params from `~ init`).
    Bench(BenchArgs),
    /// Train a circuit (or a classical MLP) as the actor of PPO agents on CartPole.
    Train(Box<cvc::rl::config::TrainArgs>),
    /// Learning-curve figures and summary tables of training runs.
    Report(cvc::report::cli::ReportArgs),
    /// Draw a circuit: quantikz-style SVG, or text for the terminal.
    Draw(cvc::report::cli::DrawArgs),
    /// Replay the policy stored in a training checkpoint.
    Eval {
        checkpoint: PathBuf,
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Take the most probable action instead of sampling.
        #[arg(long)]
        greedy: bool,
        /// Seed of the resets (and of the action sampling).
        #[arg(long, default_value_t = 12345)]
        seed: u64,
    },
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
        /// Also run each clean file at its initial parameters over a grid of inputs and warn
        /// (W0011) when the state loses more than 1% of its norm to the cutoff.
        #[arg(long)]
        simulate: bool,
        /// Seed of the ChaCha8 generator that draws params from their `~ init` (--simulate).
        #[arg(long, default_value_t = 0)]
        init_seed: u64,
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
    /// Format circuit files in place (canonical layout; `-` formats standard input).
    Fmt(FmtArgs),
    /// Run the language server on standard input/output (LSP 3.17).
    Lsp,
}

/// Arguments of `cvc fmt`.
#[derive(clap::Args)]
struct FmtArgs {
    /// Files to format; `-` reads standard input and writes standard output.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Write nothing; list the files that would change and exit 1 if any would.
    #[arg(long)]
    check: bool,
    /// Write nothing; print a unified diff of each change and exit 1 if any.
    #[arg(long)]
    diff: bool,
    /// Override the dialect the file extension picks (standard input is `.cv` by default).
    #[arg(long, value_enum)]
    dialect: Option<DialectArg>,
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

/// The file's IR; on errors in the file, renders them (as `cvc check` does) and exits 1.
fn compile_or_exit(a: &CircuitArgs) -> cvc::ir::program::Program {
    let color = render::use_color(std::io::stderr().is_terminal());
    let c = cvc::check(&a.file, &options(a.dialect, a.max_bytes as u64));
    for d in c.diagnostics.iter().filter(|d| d.is_error()) {
        eprint!("{}", render::render(d, &c.sources, color));
    }
    match c.program {
        Some(p) => p,
        None => std::process::exit(1),
    }
}

/// `cvc bench`: exit 0 on success, 1 on errors in the file or the flags.
fn bench_command(a: BenchArgs) -> anyhow::Result<()> {
    use cvc::exec::bench::{bench_program, BenchOptions};
    let program = compile_or_exit(&a.circuit);
    let opts = BenchOptions {
        cutoff: a.circuit.cutoff,
        batch: a.batch,
        samples: a.samples,
        seed: a.init_seed,
        max_bytes: a.circuit.max_bytes,
        ..BenchOptions::default()
    };
    match bench_program(&program, &opts) {
        Ok(r) => match a.circuit.format {
            Format::Json => println!("{}", r.to_json()),
            Format::Human => print!("{}", r.to_text()),
        },
        Err(e) => {
            eprintln!("error: {}: {e}", a.circuit.file.display());
            std::process::exit(1);
        }
    }
    Ok(())
}

/// `cvc run` / `cvc grad`: exit 0 on success, 1 on errors in the file or the flags.
fn run_command(a: RunArgs, grad: bool) -> anyhow::Result<()> {
    use cvc::exec::cli::{parse_assignment, run_program, RunOptions};
    let program = compile_or_exit(&a.circuit);
    let fail = |e: &dyn std::fmt::Display| -> ! {
        eprintln!("error: {e}");
        std::process::exit(1);
    };
    let mut opts = RunOptions {
        init_seed: a.init_seed,
        cutoff: a.circuit.cutoff,
        grad,
        max_bytes: Some(a.circuit.max_bytes),
        shots: a.shots,
        shot_seed: a.shot_seed,
        ..RunOptions::default()
    };
    for s in &a.inputs {
        opts.inputs
            .push(parse_assignment(s).unwrap_or_else(|e| fail(&e)));
    }
    for s in &a.binds {
        let (n, v) = parse_assignment(s).unwrap_or_else(|e| fail(&e));
        match v.as_slice() {
            [x] => opts.binds.push((n, *x)),
            _ => fail(&format!("--bind {s}: expected one value")),
        }
    }
    if let Some(p) = &a.params {
        match std::fs::read_to_string(p) {
            Ok(t) => opts.params_json = Some(t),
            Err(e) => fail(&format!("cannot read `{}`: {e}", p.display())),
        }
    }
    let report = run_program(&program, &opts).unwrap_or_else(|e| fail(&e));
    match a.circuit.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&report.to_json())?),
        Format::Human => print!("{}", report.to_text()),
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(a) => run_command(a, false),
        Command::Grad(a) => run_command(a, true),
        Command::Bench(a) => bench_command(a),
        Command::Train(args) => train_command(*args),
        Command::Report(a) => std::process::exit(cvc::report::cli::report_main(&a)),
        Command::Draw(a) => std::process::exit(cvc::report::cli::draw_main(&a)),
        Command::Eval {
            checkpoint,
            episodes,
            greedy,
            seed,
        } => eval_command(&checkpoint, episodes, greedy, seed),
        Command::Check {
            files,
            format,
            dialect,
            deny_warnings,
            max_state_bytes,
            simulate,
            init_seed,
        } => {
            let opts = options(dialect, max_state_bytes);
            let color = render::use_color(std::io::stderr().is_terminal());
            let (mut errors, mut warnings) = (false, false);
            for f in &files {
                let mut c = cvc::check(f, &opts);
                // Only a file without errors has a program to run; the lint is a warning like
                // the others, so it goes through the same renderers and --deny-warnings.
                if let (true, Some(p)) = (simulate, &c.program) {
                    let ds = cvc::exec::norm_lint::norm_lint(p, init_seed, c.target_span);
                    c.diagnostics.extend(ds);
                }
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
        Command::Fmt(a) => std::process::exit(fmt_command(&a)),
        Command::Lsp => {
            cvc::lsp::serve_stdio()?;
            Ok(())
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

/// `cvc train`: exit 1 on bad flags, an unreadable circuit or a refused checkpoint.
fn train_command(args: cvc::rl::config::TrainArgs) -> anyhow::Result<()> {
    use cvc::rl::train;
    let (cfg, run) = match &args.resume {
        Some(dir) => {
            if args.config.is_some() {
                anyhow::bail!("--resume takes the run's own config.toml; drop --config");
            }
            let mut cfg = train::load_run_config(dir)?;
            args.apply(&mut cfg);
            (cfg, dir.clone())
        }
        None => {
            let cfg = args.resolve().map_err(anyhow::Error::msg)?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| train::fresh_run_dir(&cfg.label));
            (cfg, out)
        }
    };
    let bars = train::BarProgress::new(
        cfg.agents,
        cfg.episodes,
        !args.no_progress && std::io::stderr().is_terminal(),
    );
    let opts = train::RunOptions {
        jobs: args.jobs,
        interrupt_after: None,
    };
    let summary = match &args.resume {
        Some(_) => train::resume(&cfg, &run, &opts, &bars)?,
        None => train::train(&cfg, &run, &opts, &bars)?,
    };
    let kept: Vec<_> = summary.agents_summary.iter().filter(|a| a.kept).collect();
    let n = kept.len().max(1) as f64;
    let ma = kept.iter().map(|a| a.final_ma20).sum::<f64>() / n;
    let cpu = kept.iter().map(|a| a.cpu_s).sum::<f64>() / n;
    println!(
        "{}: {} agents ({} kept) x {} episodes; mean final MA20 {:.1}; mean CPU {:.2} s/agent",
        run.display(),
        summary.agents,
        kept.len(),
        summary.episodes,
        ma,
        cpu
    );
    Ok(())
}

/// `cvc eval`: replays a checkpoint's policy.
fn eval_command(
    checkpoint: &std::path::Path,
    episodes: usize,
    greedy: bool,
    seed: u64,
) -> anyhow::Result<()> {
    let r = cvc::rl::train::eval(checkpoint, episodes, greedy, seed)?;
    for (i, ret) in r.returns.iter().enumerate() {
        println!("episode {}: return {}", i + 1, ret);
    }
    let mean = r.returns.iter().sum::<f64>() / r.returns.len().max(1) as f64;
    println!("mean return {mean:.2} over {} episodes", r.returns.len());
    Ok(())
}

/// `cvc fmt`: 0 when every file was formatted (or, with `--check`/`--diff`, already was),
/// 1 when a file would change under `--check`/`--diff` or could not be formatted.
fn fmt_command(a: &FmtArgs) -> i32 {
    use cvc::syntax::format::{format_source, unified_diff, FormatError};
    use std::io::{Read, Write};
    let color = render::use_color(std::io::stderr().is_terminal());
    let mut status = 0;
    for path in &a.files {
        let stdin = path.as_os_str() == "-";
        let name = if stdin {
            "<stdin>".to_string()
        } else {
            path.display().to_string()
        };
        let mut text = String::new();
        let read = if stdin {
            std::io::stdin().read_to_string(&mut text).map(|_| ())
        } else {
            std::fs::read_to_string(path).map(|t| text = t)
        };
        if let Err(e) = read {
            eprintln!("error: cannot read `{name}`: {e}");
            status = 1;
            continue;
        }
        let dialect = match a.dialect {
            Some(DialectArg::Xbb) => cvc::Dialect::Xbb,
            Some(DialectArg::Cv) => cvc::Dialect::Cv,
            None if stdin => cvc::Dialect::Cv,
            None => cvc::dialect_of(path),
        };
        let formatted = match format_source(cvc::source::FileId(0), &text, dialect) {
            Ok(f) => f,
            Err(FormatError::Syntax(diags)) => {
                let mut sources = cvc::source::SourceMap::new();
                sources.add(cvc::source::SourceFile::new(name.clone(), text.clone()));
                for d in &diags {
                    eprint!("{}", render::render(d, &sources, color));
                }
                eprintln!("error: `{name}` has syntax errors; not formatted");
                status = 1;
                continue;
            }
            Err(e) => {
                eprintln!("error: `{name}`: {e}");
                status = 1;
                continue;
            }
        };
        let changed = formatted != text;
        if a.check || a.diff {
            if changed {
                status = 1;
                if a.check {
                    println!("{name}");
                }
                if a.diff {
                    print!("{}", unified_diff(&text, &formatted, &name));
                }
            }
            continue;
        }
        if stdin {
            print!("{formatted}");
            let _ = std::io::stdout().flush();
        } else if changed {
            if let Err(e) = write_atomically(path, &formatted) {
                eprintln!("error: cannot write `{name}`: {e}");
                status = 1;
            }
        }
    }
    status
}

/// Writes a file by renaming a finished temporary file over it, so a reader (or a crash)
/// never sees half a file; the temporary sits beside the target (same file system).
fn write_atomically(path: &std::path::Path, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let file_name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = dir.join(format!(".{file_name}.cvc-fmt.{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        if let Ok(meta) = std::fs::metadata(path) {
            std::fs::set_permissions(&tmp, meta.permissions())?;
        }
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
