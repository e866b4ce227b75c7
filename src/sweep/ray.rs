//! The Ray engine: writes the driver shipped in the binary (`ray_driver.py`) and the job
//! (`ray_job.json`: the cluster's address, the `cvc` binary, the trials) into the sweep
//! directory, runs the driver with the given Python, and records the events it prints (one
//! JSON object a line) in the trials' directories. The driver needs `ray==2.52.1`.

use super::engine::{mark_finished, mark_started, select, Event, Outcome};
use super::plan::Trial;
use super::state::{is_done, EngineLock, Holder};
use super::{io, read_text, write_atomic, SweepError};
use std::collections::HashMap;
use std::io::BufRead as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The driver script, written to `SWEEP_DIR/ray_driver.py` at run time.
pub const DRIVER: &str = include_str!("ray_driver.py");
/// The version of `ray` the driver is tested with.
pub const RAY_VERSION: &str = "2.52.1";

/// How the Ray engine runs.
#[derive(Clone, Debug)]
pub struct RayOptions {
    /// The Python interpreter with `ray` installed.
    pub python: PathBuf,
    /// The running cluster (`HOST:PORT`, as `ray start --head` prints, or `ray://...`).
    pub address: String,
    /// The `cvc` binary, at the same path on every node.
    pub cvc: PathBuf,
    /// Further attempts after a failed one.
    pub retries: usize,
}

#[derive(serde::Deserialize)]
struct DriverEvent {
    event: String,
    id: String,
    #[serde(default)]
    attempt: usize,
    #[serde(default)]
    resumed: bool,
    #[serde(default)]
    node: Option<String>,
    #[serde(default)]
    reason: String,
}

fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Runs the trials of `trials` that are not done as Ray tasks on the cluster at
/// `opts.address`.
pub fn run_ray(
    dir: &Path,
    trials: &[Trial],
    opts: &RayOptions,
    on_event: &(dyn Fn(&Event) + Sync),
) -> Result<Outcome, SweepError> {
    let _lock = EngineLock::acquire(dir, "ray")?;
    let mut out = Outcome::default();
    let todo = select(dir, trials, &mut out);
    if todo.is_empty() {
        return Ok(out);
    }
    let abs = std::fs::canonicalize(dir).map_err(io(dir))?;
    let driver = abs.join("ray_driver.py");
    write_atomic(&driver, DRIVER)?;
    let job = serde_json::json!({
        "address": opts.address,
        "cvc": opts.cvc,
        "retries": opts.retries,
        "trials": todo.iter().map(|t| serde_json::json!({
            "id": t.id,
            "dir": t.dir(&abs),
        })).collect::<Vec<_>>(),
    });
    let job_path = abs.join("ray_job.json");
    write_atomic(&job_path, &job.to_string())?;
    let log_path = abs.join("ray_driver.log");
    let log = std::fs::File::create(&log_path).map_err(io(&log_path))?;
    let mut cmd = Command::new(&opts.python);
    cmd.arg(&driver)
        .arg(&job_path)
        .current_dir(&abs)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(log);
    if std::env::var_os("RAY_USAGE_STATS_ENABLED").is_none() {
        // Nothing a sweep does should contact the outside.
        cmd.env("RAY_USAGE_STATS_ENABLED", "0");
    }
    let mut child = cmd.spawn().map_err(|e| {
        SweepError::Ray(format!(
            "cannot start the Ray driver with {}: {e}; name a Python with `ray=={RAY_VERSION}` \
             installed with --ray-python",
            opts.python.display()
        ))
    })?;
    let by_id: HashMap<&str, &Trial> = todo.iter().map(|t| (t.id.as_str(), *t)).collect();
    let mut attempts: HashMap<String, usize> = HashMap::new();
    let mut events = 0;
    if let Some(stdout) = child.stdout.take() {
        for line in std::io::BufReader::new(stdout).lines() {
            let line = line.map_err(io(&driver))?;
            let Ok(ev) = serde_json::from_str::<DriverEvent>(&line) else {
                continue;
            };
            let Some(t) = by_id.get(ev.id.as_str()).copied() else {
                continue;
            };
            events += 1;
            match ev.event.as_str() {
                "started" => {
                    attempts.insert(ev.id.clone(), ev.attempt);
                    mark_started(dir, t, &Holder::me("ray", None))?;
                    on_event(&Event::Started {
                        id: ev.id,
                        attempt: ev.attempt,
                        resumed: ev.resumed,
                    });
                }
                "retry" => on_event(&Event::Retry {
                    id: ev.id,
                    reason: ev.reason,
                }),
                "done" if is_done(dir, t) => {
                    mark_finished(dir, t, attempts.get(&ev.id).copied().unwrap_or(1), None)?;
                    out.ran += 1;
                    on_event(&Event::Done {
                        id: ev.id,
                        node: ev.node,
                    });
                }
                "done" | "failed" => {
                    let reason = if ev.event == "done" {
                        "the task ended but the run it returned is incomplete".to_string()
                    } else {
                        ev.reason
                    };
                    let n = attempts.get(&ev.id).copied().unwrap_or(1);
                    mark_finished(dir, t, n, Some(&reason))?;
                    out.failed.push((ev.id.clone(), reason.clone()));
                    on_event(&Event::Failed { id: ev.id, reason });
                }
                _ => {}
            }
        }
    }
    let status = child.wait().map_err(io(&driver))?;
    let log_text = read_text(&log_path).unwrap_or_default();
    if !status.success() && out.failed.is_empty() {
        // The driver stopped without reporting trials: Python, `ray` or the cluster.
        for t in &todo {
            let running = super::state::running_path(dir, t);
            super::state::remove_if_present(&running)?;
        }
        let why = match status.code() {
            Some(3) | Some(4) => tail(&log_text, 3),
            _ => format!(
                "the Ray driver stopped ({}) after {events} events; the end of {}:\n{}",
                super::local::describe_exit(status).replace("cvc train", "it"),
                log_path.display(),
                tail(&log_text, 15)
            ),
        };
        return Err(SweepError::Ray(why));
    }
    out.failed.sort();
    Ok(out)
}
