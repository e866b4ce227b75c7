//! Why training, resuming or evaluating could not run ([`TrainError`]), and the I/O error
//! that names its file.

use super::actor::ActorError;
use super::checkpoint::CheckpointError;
use super::env::EnvError;
use std::path::{Path, PathBuf};

/// Why training could not run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("{0}")]
    Policy(String),
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        /// Not a `#[source]`: the message already says it, and a source would repeat it
        /// as the "Caused by:" line of the binary's report.
        error: std::io::Error,
    },
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("{0}")]
    Resume(String),
    /// A buffer sized by the settings would exceed the memory limit.
    #[error("{0}")]
    Memory(String),
    #[error("run interrupted after episode {0}")]
    Interrupted(usize),
    /// The environment could not be made.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The policy gave no finite output, or an update left a parameter non-finite: training
    /// stops at once (the rows and checkpoint written before it are kept) instead of acting on
    /// NaN or skipping every later update.
    #[error("agent {agent}, episode {episode}: {why}")]
    PolicyFault {
        agent: usize,
        episode: usize,
        why: String,
    },
    /// The environment failed during a run (e.g. a bridged process died): the checkpoint
    /// written before it is intact, so `--resume` continues from there.
    #[error("agent {agent}, episode {episode}: {error}")]
    EnvStep {
        agent: usize,
        episode: usize,
        /// Not a `#[source]`: the message already says it, and a source would repeat it
        /// as the "Caused by:" line of the binary's report.
        error: EnvError,
    },
}

impl From<ActorError> for TrainError {
    fn from(e: ActorError) -> Self {
        match e {
            ActorError::Policy(m) => TrainError::Policy(m),
            ActorError::Io { path, error } => TrainError::Io { path, error },
        }
    }
}

/// Maps an I/O error on `path` to [`TrainError::Io`] naming it.
pub(crate) fn io(path: &Path) -> impl Fn(std::io::Error) -> TrainError + '_ {
    move |error| TrainError::Io {
        path: path.to_path_buf(),
        error,
    }
}
