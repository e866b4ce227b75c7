//! The local engine: `workers` threads, each taking the next trial of the plan and running the
//! `cvc` binary on it (`cvc train` in the trial's directory, its output appended to
//! `train.log`), retrying a failed attempt from its checkpoints up to `retries` times.

use super::engine::{mark_finished, mark_started, select, Event, Outcome};
use super::plan::{train_args, Trial};
use super::state::{is_done, last_failure, EngineLock, Holder};
use super::{io, SweepError};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Mutex;

/// How the local engine runs.
#[derive(Clone, Debug)]
pub struct LocalOptions {
    /// Trials at once (0: one per core).
    pub workers: usize,
    /// The `cvc` binary each trial runs.
    pub cvc: PathBuf,
    /// Further attempts after a failed one.
    pub retries: usize,
}

/// One trial's end: `None` when it finished, else (id, reason); `Err` when the sweep
/// directory cannot be written.
type TrialResult = Result<Option<(String, String)>, SweepError>;

/// How a process ended, in words.
pub fn describe_exit(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt as _;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("cvc train exited with status {c}"),
        (None, Some(s)) => format!("cvc train was killed by signal {s}"),
        _ => "cvc train ended abnormally".into(),
    }
}

/// The worker count `workers` asks for (0: the machine's cores).
pub fn worker_count(workers: usize) -> usize {
    match workers {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}

/// Runs every trial of `trials` that is not done (nor held by a live process) on this
/// machine. Trials start in plan order; results do not depend on `workers` or on the order
/// they finish in.
pub fn run_local(
    dir: &Path,
    trials: &[Trial],
    opts: &LocalOptions,
    on_event: &(dyn Fn(&Event) + Sync),
) -> Result<Outcome, SweepError> {
    let _lock = EngineLock::acquire(dir, "local")?;
    let mut out = Outcome::default();
    let todo = select(dir, trials, &mut out);
    let queue = Mutex::new(todo.into_iter());
    let results: Mutex<Vec<TrialResult>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..worker_count(opts.workers) {
            s.spawn(|| loop {
                let next = queue.lock().map(|mut q| q.next()).unwrap_or(None);
                let Some(t) = next else { break };
                let r = run_trial(dir, t, opts, on_event);
                let stop = r.is_err();
                if let Ok(mut v) = results.lock() {
                    v.push(r);
                }
                if stop {
                    break;
                }
            });
        }
    });
    for r in results.into_inner().unwrap_or_default() {
        match r? {
            None => out.ran += 1,
            Some(f) => out.failed.push(f),
        }
    }
    out.failed.sort();
    Ok(out)
}

/// All attempts of one trial: `Ok(None)` when it finished, `Ok(Some((id, reason)))` when the
/// last attempt failed; `Err` only when the sweep directory itself cannot be written.
fn run_trial(
    dir: &Path,
    t: &Trial,
    opts: &LocalOptions,
    on_event: &(dyn Fn(&Event) + Sync),
) -> TrialResult {
    let tdir = t.dir(dir);
    let log_path = tdir.join("train.log");
    let attempts = opts.retries + 1;
    for attempt in 1..=attempts {
        let args = train_args(&tdir);
        let resumed = args.get(1).is_some_and(|a| a == "--resume");
        let mut log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(io(&log_path))?;
        writeln!(log, "== attempt {attempt}: cvc {}", args.join(" ")).map_err(io(&log_path))?;
        let err_log = log.try_clone().map_err(io(&log_path))?;
        let spawned = Command::new(&opts.cvc)
            .args(&args)
            .current_dir(&tdir)
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err_log)
            .spawn();
        let reason = match spawned {
            Err(e) => format!("cannot start {}: {e}", opts.cvc.display()),
            Ok(mut child) => {
                mark_started(dir, t, &Holder::me("local", Some(child.id())))?;
                on_event(&Event::Started {
                    id: t.id.clone(),
                    attempt,
                    resumed,
                });
                match child.wait() {
                    Ok(st) if st.success() && is_done(dir, t) => {
                        mark_finished(dir, t, attempt, None)?;
                        on_event(&Event::Done {
                            id: t.id.clone(),
                            node: None,
                        });
                        return Ok(None);
                    }
                    Ok(st) if st.success() => {
                        "cvc train exited 0 but the run is incomplete".to_string()
                    }
                    Ok(st) => describe_exit(st),
                    Err(e) => format!("waiting for cvc train: {e}"),
                }
            }
        };
        let last = last_failure(dir, t);
        let reason = if last.is_empty() {
            reason
        } else {
            format!("{reason}: {last}")
        };
        if attempt < attempts {
            on_event(&Event::Retry {
                id: t.id.clone(),
                reason,
            });
        } else {
            mark_finished(dir, t, attempt, Some(&reason))?;
            on_event(&Event::Failed {
                id: t.id.clone(),
                reason: reason.clone(),
            });
            return Ok(Some((t.id.clone(), reason)));
        }
    }
    Ok(None)
}
