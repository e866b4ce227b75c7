//! A run's directory: its exclusive lock, the circuit it trains (its own `circuit.cv`, hashed
//! so a checkpoint of another circuit is refused), where its agents and config live, and the
//! I/O error that names the file.

use super::actor::{circuit_name, circuit_source};
use super::checkpoint::{self, AgentState};
use super::circuit_policy::compile_source;
use super::config::Config;
use super::error::{io, TrainError};
use crate::ir::program::Program;
use std::path::{Path, PathBuf};

/// Exclusive hold on a run directory (an advisory lock on `RUN/.lock`), released when dropped:
/// two trainings into one directory cannot both proceed.
pub struct RunLock {
    _file: std::fs::File,
}

/// Takes `run`'s lock, refusing when another training holds it.
pub fn lock_run(run: &Path) -> Result<RunLock, TrainError> {
    let path = run.join(".lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(io(&path))?;
    match file.try_lock() {
        Ok(()) => Ok(RunLock { _file: file }),
        Err(std::fs::TryLockError::WouldBlock) => Err(TrainError::Resume(format!(
            "{}: another training is using this run directory (it holds {})",
            run.display(),
            path.display()
        ))),
        Err(std::fs::TryLockError::Error(e)) => Err(io(&path)(e)),
    }
}

/// What every agent of a run is built from: the config with its circuit read from the run's
/// own `circuit.cv` (so editing or moving the original changes nothing), that source's hash,
/// and its program (to name the parameters in checkpoints).
pub(crate) struct RunCircuit {
    pub built: Config,
    pub hash: String,
    pub program: Option<Program>,
}

/// FNV-1a 64 of a circuit's source text, hex (the hash checkpoints record).
pub fn circuit_hash(text: &str) -> String {
    format!("{:016x}", checkpoint::fnv1a64(text.as_bytes()))
}

pub(crate) fn run_circuit(cfg: &Config, run: Option<&Path>) -> Result<RunCircuit, TrainError> {
    let mut built = cfg.clone();
    if cfg.policy != "circuit" {
        return Ok(RunCircuit {
            built,
            hash: String::new(),
            program: None,
        });
    }
    if let Some(copy) = run.map(|r| r.join("circuit.cv")).filter(|c| c.is_file()) {
        built.circuit = copy.display().to_string();
    }
    let text = circuit_source(&built)?;
    // A circuit that does not compile is reported when the agents build their actors.
    let program = compile_source(&circuit_name(&built), &text).ok();
    Ok(RunCircuit {
        hash: circuit_hash(&text),
        built,
        program,
    })
}

/// Refuses a checkpoint trained on another circuit than `rc`'s.
pub(crate) fn check_circuit_hash(
    st: &AgentState,
    rc: &RunCircuit,
    ckpt: &Path,
) -> Result<(), TrainError> {
    if !st.circuit_hash.is_empty() && st.circuit_hash != rc.hash {
        return Err(TrainError::Resume(format!(
            "{}: trained on a circuit with hash {}, but {} now hashes to {}; the circuit \
             changed since (restore it, or start a new run)",
            ckpt.display(),
            st.circuit_hash,
            circuit_name(&rc.built),
            rc.hash
        )));
    }
    Ok(())
}

/// Run directory of agent `i`.
pub fn agent_dir(run: &Path, i: usize) -> PathBuf {
    run.join(format!("agent_{i:03}"))
}

/// The first of `runs/<label>`, `runs/<label>-2`, ... that holds no run yet.
pub fn fresh_run_dir(label: &str) -> PathBuf {
    let base = Path::new("runs");
    (1..)
        .map(|i| match i {
            1 => base.join(label),
            _ => base.join(format!("{label}-{i}")),
        })
        .find(|d| !d.join("config.toml").exists())
        .unwrap_or_else(|| base.join(label))
}

/// Load `run/config.toml` (the resolved config of an earlier run, older forms mapped).
pub fn load_run_config(run: &Path) -> Result<Config, TrainError> {
    Config::from_toml_file(&run.join("config.toml")).map_err(TrainError::Resume)
}
