//! `cvc sweep plan|run|status|merge`: a grid of training runs from one sweep file, run on this
//! machine's cores or a Ray cluster, with its progress on stderr and its table on stdout.

use clap::{Args, Subcommand, ValueEnum};
use cvc::sweep::engine::{Event, Outcome};
use cvc::sweep::local::{run_local, worker_count, LocalOptions};
use cvc::sweep::plan::{self, Trial};
use cvc::sweep::ray::{run_ray, RayOptions};
use cvc::sweep::spec::Spec;
use cvc::sweep::state::{self, TrialState};
use cvc::sweep::{merge, SweepError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: SweepCommand,
}

#[derive(Subcommand, Debug)]
pub enum SweepCommand {
    /// Write the plan: trials.jsonl (one resolved config per trial, with its id), commands.txt
    /// (one `cvc train` command line per trial, for any batch system) and the trial directories.
    Plan(Target),
    /// Run every trial not done yet on an engine (running it again resumes the sweep), then
    /// merge when all are done.
    Run(RunArgs),
    /// Each trial's state: done, running, failed (with the reason) or pending.
    Status(StatusArgs),
    /// The table over the grid (Markdown and CSV) and each cell's learning-curve figure.
    Merge(MergeArgs),
}

/// The sweep: a sweep file, or the directory it was planned into.
#[derive(Args, Debug)]
pub struct Target {
    /// SWEEP.toml, or a sweep directory (one holding trials.jsonl).
    pub sweep: PathBuf,
    /// The sweep directory of a SWEEP.toml (default: sweeps/<name>).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum EngineArg {
    /// This machine's cores, one trial per worker.
    Local,
    /// Ray tasks (one CPU each) on a running cluster.
    Ray,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub target: Target,
    #[arg(long, value_enum, default_value_t = EngineArg::Local)]
    pub engine: EngineArg,
    /// Trials at once on the local engine (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub workers: usize,
    /// Further attempts of a failed trial, each resuming from its checkpoints.
    #[arg(long, default_value_t = 2)]
    pub retries: usize,
    /// The Ray cluster's address (HOST:PORT of its head, as `ray start --head` prints).
    #[arg(long, env = "RAY_ADDRESS")]
    pub ray_address: Option<String>,
    /// The Python with `ray==2.52.1` that runs the Ray driver.
    #[arg(long, default_value = "python3")]
    pub ray_python: PathBuf,
    /// The cvc binary the trials run (default: this one; on Ray, at the same path on every node).
    #[arg(long)]
    pub cvc: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct StatusArgs {
    #[command(flatten)]
    pub target: Target,
    /// One line per trial (default: the counts, and the trials that are not done).
    #[arg(long)]
    pub all: bool,
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    #[command(flatten)]
    pub target: Target,
    /// Where to write the table and figures (default: SWEEP_DIR/merged).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Tables only, no figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// `cvc sweep`: returns the exit code (0: done; 1: an error or failed trials).
pub fn sweep_command(args: SweepArgs) -> i32 {
    let r = match args.command {
        SweepCommand::Plan(t) => plan_command(&t),
        SweepCommand::Run(a) => run_command(&a),
        SweepCommand::Status(a) => status_command(&a),
        SweepCommand::Merge(a) => merge_command(&a),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("cvc sweep: {e}");
            1
        }
    }
}

fn cvc_binary(given: &Option<PathBuf>) -> Result<PathBuf, SweepError> {
    match given {
        Some(p) => Ok(std::fs::canonicalize(p).unwrap_or_else(|_| p.clone())),
        None => std::env::current_exe().map_err(|source| SweepError::Io {
            path: PathBuf::from("cvc"),
            source,
        }),
    }
}

/// The sweep directory and its trials; a sweep file is planned first when `write` (planning
/// is idempotent: the same file plans the same trials).
fn open(t: &Target, write: bool, cvc: &Path) -> Result<(PathBuf, Vec<Trial>), SweepError> {
    if t.sweep.is_dir() {
        if !plan::is_sweep_dir(&t.sweep) {
            return Err(SweepError::Corrupt {
                path: t.sweep.clone(),
                msg: "not a sweep directory (no trials.jsonl); give the sweep file".into(),
            });
        }
        let trials = plan::load_plan(&t.sweep)?;
        return Ok((t.sweep.clone(), trials));
    }
    let spec = Spec::from_file(&t.sweep)?;
    let dir = t
        .dir
        .clone()
        .unwrap_or_else(|| Path::new("sweeps").join(&spec.name));
    let trials = if write {
        plan::write_plan(&spec, &dir, cvc)?
    } else {
        plan::load_plan(&dir)?
    };
    Ok((dir, trials))
}

fn plan_command(t: &Target) -> Result<i32, SweepError> {
    let cvc = cvc_binary(&None)?;
    let (dir, trials) = open(t, true, &cvc)?;
    let cells = trials.iter().map(|t| t.cell + 1).max().unwrap_or(0);
    let agents: usize = trials.iter().map(|t| t.agents).sum();
    println!(
        "{}: {} trials ({cells} cells, {agents} agents); {} and {}",
        dir.display(),
        trials.len(),
        dir.join("trials.jsonl").display(),
        dir.join("commands.txt").display()
    );
    Ok(0)
}

fn agents_text(t: &Trial) -> String {
    if t.agents == 1 {
        format!("agent {}", t.first_agent)
    } else {
        format!("agents {}-{}", t.first_agent, t.first_agent + t.agents - 1)
    }
}

fn run_command(a: &RunArgs) -> Result<i32, SweepError> {
    let cvc = cvc_binary(&a.cvc)?;
    let (dir, trials) = open(&a.target, true, &cvc)?;
    let by_id: HashMap<&str, &Trial> = trials.iter().map(|t| (t.id.as_str(), t)).collect();
    let total = trials.len();
    let done = AtomicUsize::new(trials.iter().filter(|t| state::is_done(&dir, t)).count());
    let name = |id: &str| {
        by_id
            .get(id)
            .map(|t| format!("{id} ({}, {})", t.cell_label, agents_text(t)))
            .unwrap_or_else(|| id.to_string())
    };
    let on_event = |e: &Event| match e {
        Event::Started {
            id,
            attempt,
            resumed,
        } => {
            let how = if *resumed { "resume" } else { "start" };
            let again = if *attempt > 1 {
                format!(" (attempt {attempt})")
            } else {
                String::new()
            };
            eprintln!("{how} {}{again}", name(id));
        }
        Event::Done { id, node } => {
            let n = done.fetch_add(1, Ordering::SeqCst) + 1;
            let on = node
                .as_ref()
                .map(|n| format!(" on {n}"))
                .unwrap_or_default();
            eprintln!("done  {}{on} [{n}/{total}]", name(id));
        }
        Event::Retry { id, reason } => eprintln!("retry {}: {reason}", name(id)),
        Event::Failed { id, reason } => eprintln!("FAILED {}: {reason}", name(id)),
    };
    let outcome: Outcome = match a.engine {
        EngineArg::Local => {
            let opts = LocalOptions {
                workers: worker_count(a.workers),
                cvc,
                retries: a.retries,
            };
            eprintln!(
                "{}: {total} trials on {} local workers",
                dir.display(),
                opts.workers
            );
            run_local(&dir, &trials, &opts, &on_event)?
        }
        EngineArg::Ray => {
            let address = a.ray_address.clone().ok_or_else(|| {
                SweepError::Ray(
                    "no Ray cluster: give --ray-address HOST:PORT or set RAY_ADDRESS".into(),
                )
            })?;
            let opts = RayOptions {
                python: a.ray_python.clone(),
                address,
                cvc,
                retries: a.retries,
            };
            eprintln!(
                "{}: {total} trials on the Ray cluster at {}",
                dir.display(),
                opts.address
            );
            run_ray(&dir, &trials, &opts, &on_event)?
        }
    };
    eprintln!(
        "{} trials: {} run now, {} done before, {} held by other processes, {} failed",
        total,
        outcome.ran,
        outcome.skipped,
        outcome.busy.len(),
        outcome.failed.len()
    );
    for b in &outcome.busy {
        eprintln!("  still running: {b}");
    }
    if !outcome.failed.is_empty() {
        return Err(SweepError::Failed(outcome.failed));
    }
    if outcome.ran + outcome.skipped == total {
        let out = merge::merge(&dir, &dir.join("merged"), true)?;
        print!("{}", out.markdown);
        eprintln!("merged into {}", dir.join("merged").display());
    }
    Ok(0)
}

fn status_command(a: &StatusArgs) -> Result<i32, SweepError> {
    let (dir, trials) = open(&a.target, false, Path::new("cvc"))?;
    let states = state::states(&dir, &trials);
    let mut counts = [0usize; 4];
    for (t, s) in trials.iter().zip(&states) {
        let (k, detail) = match s {
            TrialState::Done => (0, String::new()),
            TrialState::Running(who) => (1, who.clone()),
            TrialState::Failed { attempts, reason } => {
                (2, format!("after {attempts} attempt(s): {reason}"))
            }
            TrialState::Pending { episodes: 0 } => (3, String::new()),
            TrialState::Pending { episodes } => {
                (3, format!("interrupted after {episodes} episodes"))
            }
        };
        counts[k] += 1;
        if a.all || k != 0 {
            let line = format!(
                "{}  {:<7}  {} ({})  {detail}",
                t.id,
                s.word(),
                t.cell_label,
                agents_text(t)
            );
            println!("{}", line.trim_end());
        }
    }
    println!(
        "{}: {} trials: {} done, {} running, {} failed, {} pending",
        dir.display(),
        trials.len(),
        counts[0],
        counts[1],
        counts[2],
        counts[3]
    );
    Ok(0)
}

fn merge_command(a: &MergeArgs) -> Result<i32, SweepError> {
    let (dir, _) = open(&a.target, false, Path::new("cvc"))?;
    let out_dir = a.out.clone().unwrap_or_else(|| dir.join("merged"));
    let out = merge::merge(&dir, &out_dir, !a.no_figures)?;
    print!("{}", out.markdown);
    for f in &out.files {
        eprintln!("wrote {}", f.display());
    }
    Ok(0)
}
