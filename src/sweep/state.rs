//! Where each trial stands, read from its directory: done (`run/summary.json` covers all its
//! agents and episodes), running (`running.json` names a live holder), failed (`failed.json`,
//! the reason after the last retry) or pending (possibly interrupted, with its progress); and
//! the sweep directory's engine lock (`engine.json`).

use super::plan::Trial;
use super::{io, read_text, write_atomic, SweepError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A trial's state.
#[derive(Clone, Debug, PartialEq)]
pub enum TrialState {
    Done,
    /// Held by a live process: who holds it.
    Running(String),
    /// Given up after its retries (the last attempt's reason); the next `run` tries again.
    Failed {
        attempts: usize,
        reason: String,
    },
    /// Not started (`episodes = 0`) or interrupted after `episodes` episodes of its first agent.
    Pending {
        episodes: usize,
    },
}

impl TrialState {
    /// One word for tables: done, running, failed, pending.
    pub fn word(&self) -> &'static str {
        match self {
            TrialState::Done => "done",
            TrialState::Running(_) => "running",
            TrialState::Failed { .. } => "failed",
            TrialState::Pending { .. } => "pending",
        }
    }
}

/// Who runs a trial (`running.json`) or a sweep (`engine.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Holder {
    /// `local` or `ray`.
    pub engine: String,
    pub host: String,
    /// The engine's process.
    pub pid: u32,
    /// The `cvc train` process of a local trial.
    #[serde(default)]
    pub child: Option<u32>,
}

/// The last failure of a trial (`failed.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    pub attempts: usize,
    pub reason: String,
}

/// This machine's host name (`/proc/sys/kernel/hostname`; empty where there is none).
pub fn this_host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// Whether process `pid` runs on this machine: it exists (signal 0 probes without sending
/// anything) and is not a zombie (a killed process nobody has reaped yet; `/proc/PID/stat`'s
/// state `Z` or `X`).
pub fn pid_alive(pid: u32) -> bool {
    let Ok(p) = i32::try_from(pid) else {
        return false;
    };
    if p <= 0 {
        return false;
    }
    if let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) {
        // `PID (COMM) STATE ...`; COMM may hold spaces and parentheses, so split at the last `)`.
        let state = stat
            .rsplit_once(')')
            .and_then(|(_, r)| r.trim_start().chars().next());
        if matches!(state, Some('Z') | Some('X')) {
            return false;
        }
    }
    // SAFETY: kill with signal 0 only checks that the process exists and may be signalled.
    let rc = unsafe { libc::kill(p, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

impl Holder {
    /// A holder for this process.
    pub fn me(engine: &str, child: Option<u32>) -> Holder {
        Holder {
            engine: engine.into(),
            host: this_host(),
            pid: std::process::id(),
            child,
        }
    }

    /// Whether it still runs: on this machine, its engine or its `cvc train` is alive; on
    /// another, it is assumed to (nothing here can tell otherwise).
    pub fn alive(&self) -> bool {
        if self.host != this_host() {
            return true;
        }
        pid_alive(self.pid) || self.child.is_some_and(pid_alive)
    }

    pub fn describe(&self) -> String {
        let child = self
            .child
            .map(|c| format!(", cvc train pid {c}"))
            .unwrap_or_default();
        format!(
            "{} engine pid {} on {}{child}",
            self.engine, self.pid, self.host
        )
    }
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Option<T> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

pub(crate) fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), SweepError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| SweepError::Corrupt {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    write_atomic(path, &text)
}

pub(crate) fn remove_if_present(path: &Path) -> Result<(), SweepError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(path)(e)),
        _ => Ok(()),
    }
}

/// Whether the trial's run is complete: its `summary.json` lists all its agents and the run
/// has the trial's episodes.
pub fn is_done(dir: &Path, trial: &Trial) -> bool {
    let Some(s) = read_json::<crate::rl::log::Summary>(&trial.run_dir(dir).join("summary.json"))
    else {
        return false;
    };
    s.agents_summary.len() == trial.agents && s.episodes == trial.config.episodes
}

/// Episodes its first agent has logged (0 when it has not started).
fn episodes_logged(dir: &Path, trial: &Trial) -> usize {
    let csv = trial.run_dir(dir).join("agent_000").join("episodes.csv");
    std::fs::read_to_string(csv)
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// The trial's `running.json` / `failed.json`.
pub fn running_path(dir: &Path, trial: &Trial) -> PathBuf {
    trial.dir(dir).join("running.json")
}
pub fn failed_path(dir: &Path, trial: &Trial) -> PathBuf {
    trial.dir(dir).join("failed.json")
}

/// Where `trial` stands.
pub fn trial_state(dir: &Path, trial: &Trial) -> TrialState {
    if is_done(dir, trial) {
        return TrialState::Done;
    }
    if let Some(h) = read_json::<Holder>(&running_path(dir, trial)) {
        if h.alive() {
            return TrialState::Running(h.describe());
        }
    }
    if let Some(f) = read_json::<Failure>(&failed_path(dir, trial)) {
        return TrialState::Failed {
            attempts: f.attempts,
            reason: f.reason,
        };
    }
    TrialState::Pending {
        episodes: episodes_logged(dir, trial),
    }
}

/// The exclusive hold of one engine on a sweep directory (`engine.json`), released when
/// dropped. A holder that died (a killed engine) is replaced.
pub struct EngineLock {
    path: PathBuf,
}

impl EngineLock {
    pub fn acquire(dir: &Path, engine: &str) -> Result<EngineLock, SweepError> {
        let path = dir.join("engine.json");
        if let Some(h) = read_json::<Holder>(&path) {
            if h.pid != std::process::id() && h.alive() {
                return Err(SweepError::Busy(format!(
                    "{} is being run by the {}; wait for it or stop it",
                    dir.display(),
                    h.describe()
                )));
            }
        }
        write_json(&path, &Holder::me(engine, None))?;
        Ok(EngineLock { path })
    }
}

impl Drop for EngineLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The counts of each state over a plan, and the per-trial states.
pub fn states(dir: &Path, trials: &[Trial]) -> Vec<TrialState> {
    trials.iter().map(|t| trial_state(dir, t)).collect()
}

/// Why the last attempt in a `train.log` (the output of every attempt, each after a line
/// `== attempt N ...`) failed: its `Error: ` line (with the next line when it ends in `:`, as
/// `cvc`'s multi-line errors do), else its last line. The Ray driver applies the same rule.
pub fn failure_line(log: &str) -> String {
    let last = log.rsplit("\n== attempt").next().unwrap_or(log);
    let lines: Vec<&str> = last
        .lines()
        .skip(1)
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    match lines.iter().position(|l| l.starts_with("Error: ")) {
        Some(i) if lines[i].ends_with(':') && i + 1 < lines.len() => {
            format!("{} {}", lines[i], lines[i + 1])
        }
        Some(i) => lines[i].to_string(),
        None => lines.last().map(|l| l.to_string()).unwrap_or_default(),
    }
}

/// [`failure_line`] of the trial's `train.log`.
pub fn last_failure(dir: &Path, trial: &Trial) -> String {
    read_text(&trial.dir(dir).join("train.log"))
        .map(|t| failure_line(&t))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::failure_line;

    #[test]
    fn the_failure_of_the_last_attempt_is_its_error_line() {
        let log = "== attempt 1: cvc train\nError: a.cv: the circuit does not compile:\n[E0229] \
                   Error: unknown operation `Dgat`\n   ╭─[ a.cv:2:1 ]\nStack backtrace:\n  19: _start\n\
                   == attempt 2: cvc train --resume run\nError: run: no space left\n";
        assert_eq!(failure_line(log), "Error: run: no space left");
        let first = log.split("== attempt 2").next().unwrap_or("");
        assert_eq!(
            failure_line(first),
            "Error: a.cv: the circuit does not compile: [E0229] Error: unknown operation `Dgat`"
        );
        assert_eq!(failure_line("== attempt 1: x\nkilled\n"), "killed");
        assert_eq!(failure_line("== attempt 1: x\n"), "");
    }
}
