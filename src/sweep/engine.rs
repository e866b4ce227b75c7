//! What every engine shares: choosing the trials to run (all but the done and the live ones),
//! the events it reports, recording a trial's start, success and failure in its directory, and
//! the outcome of a `run`.

use super::plan::Trial;
use super::state::{self, Failure, Holder, TrialState};
use super::SweepError;
use std::path::Path;

/// What an engine reports as trials progress (for the terminal).
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Attempt `attempt` (1-based) of a trial began, resuming its run when `resumed`.
    Started {
        id: String,
        attempt: usize,
        resumed: bool,
    },
    /// A trial finished; `node` says where it ran (Ray).
    Done { id: String, node: Option<String> },
    /// An attempt failed and the trial is tried again from its checkpoints.
    Retry { id: String, reason: String },
    /// A trial failed its last attempt.
    Failed { id: String, reason: String },
}

/// What a `run` did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Trials finished by this run.
    pub ran: usize,
    /// Trials already done before it.
    pub skipped: usize,
    /// Trials another live process holds (left alone).
    pub busy: Vec<String>,
    /// (id, reason) of the trials that failed after their retries.
    pub failed: Vec<(String, String)>,
}

/// The trials `run` should execute (pending, interrupted, failed, or held by a dead process),
/// in plan order, with the outcome's counts of the rest filled in.
pub fn select<'a>(dir: &Path, trials: &'a [Trial], out: &mut Outcome) -> Vec<&'a Trial> {
    let mut todo = Vec::new();
    for t in trials {
        match state::trial_state(dir, t) {
            TrialState::Done => out.skipped += 1,
            TrialState::Running(who) => out.busy.push(format!("{} ({who})", t.id)),
            _ => todo.push(t),
        }
    }
    todo
}

/// Marks a trial as held by `holder` and clears an earlier failure.
pub fn mark_started(dir: &Path, trial: &Trial, holder: &Holder) -> Result<(), SweepError> {
    state::remove_if_present(&state::failed_path(dir, trial))?;
    state::write_json(&state::running_path(dir, trial), holder)
}

/// Records the end of a trial's last attempt: `None` for success, else the reason.
pub fn mark_finished(
    dir: &Path,
    trial: &Trial,
    attempts: usize,
    failure: Option<&str>,
) -> Result<(), SweepError> {
    state::remove_if_present(&state::running_path(dir, trial))?;
    match failure {
        None => state::remove_if_present(&state::failed_path(dir, trial)),
        Some(reason) => state::write_json(
            &state::failed_path(dir, trial),
            &Failure {
                attempts,
                reason: reason.to_string(),
            },
        ),
    }
}
