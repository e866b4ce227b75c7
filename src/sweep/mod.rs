//! Sweeps: a grid of `cvc train` runs from one file (`spec`), planned into trials with stable
//! ids (`plan`), their states on disk (`state`), run by an engine (`local`: this machine's
//! cores; `ray`: a Ray cluster), and merged into one table and figures (`merge`). Each trial is
//! exactly one `cvc train` run directory, made by the `cvc` binary itself, so determinism,
//! checkpoints and resume hold per trial. See docs/sweeps.md.

pub mod engine;
pub mod local;
pub mod merge;
pub mod plan;
pub mod ray;
pub mod spec;
pub mod state;

use std::path::{Path, PathBuf};

/// Why a sweep could not be planned, run or merged.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file is malformed (its path, then where and what).
    #[error("{path}: {msg}")]
    Spec { path: PathBuf, msg: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file of the sweep directory does not read as what it should be.
    #[error("{path}: {msg}")]
    Corrupt { path: PathBuf, msg: String },
    /// Another engine is running this sweep directory.
    #[error("{0}")]
    Busy(String),
    /// The Ray engine could not start (Python, the `ray` package or the cluster).
    #[error("{0}")]
    Ray(String),
    /// Trials that failed after their retries, each with its reason.
    #[error("{} trial(s) failed:\n{}", .0.len(), .0.iter().map(|(id, why)| format!("  {id}: {why}")).collect::<Vec<_>>().join("\n"))]
    Failed(Vec<(String, String)>),
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
}

pub(crate) fn io(path: &Path) -> impl Fn(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub(crate) fn read_text(path: &Path) -> Result<String, SweepError> {
    std::fs::read_to_string(path).map_err(io(path))
}

/// Writes `text` to `path` through a temporary file and a rename, so a reader (or a kill)
/// never sees half a file.
pub(crate) fn write_atomic(path: &Path, text: &str) -> Result<(), SweepError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}
