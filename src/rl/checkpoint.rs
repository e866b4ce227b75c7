//! Agent checkpoints: everything needed to continue a run bit-for-bit (params, optimiser and
//! RNG state, episode counter, pending transitions), written atomically (temp + fsync + rename),
//! versioned and checksummed so a truncated or corrupt file is refused with a clear error.

use super::adam::Adam;
use super::config::Config;
use super::ppo::Buffer;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "cvc-ppo-checkpoint";
pub const VERSION: u32 = 1;

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        /// Not a `#[source]`: the message already says it, and a source would repeat it
        /// as the "Caused by:" line of the binary's report.
        error: std::io::Error,
    },
    #[error("{path}: not a valid checkpoint ({reason}); it may be truncated or corrupt")]
    Corrupt { path: PathBuf, reason: String },
    #[error(
        "{path}: checkpoint version {found} is not supported (this build reads version {VERSION})"
    )]
    Version { path: PathBuf, found: u64 },
    #[error("{path}: refusing to checkpoint non-finite {what}")]
    NonFinite { path: PathBuf, what: &'static str },
}

/// ChaCha8 generator position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChaChaState {
    /// 32-byte key, hex.
    pub seed: String,
    pub stream: u64,
    /// 128-bit word position, decimal.
    pub word_pos: String,
}

/// The state of one agent between episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    pub config: Config,
    /// The environment it trained on (empty in checkpoints written before it was recorded:
    /// then `config.env` says).
    #[serde(default)]
    pub env_id: String,
    pub agent: usize,
    pub seed: u64,
    /// Episodes completed.
    pub episode: usize,
    pub actor_params: Vec<f64>,
    /// The action distribution's own parameters (a Gaussian's log standard deviations; empty
    /// for the categorical). `actor_opt` covers `[actor_params, dist_params]`.
    #[serde(default)]
    pub dist_params: Vec<f64>,
    pub critic_params: Vec<f64>,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    pub rng: ChaChaState,
    /// Environment generator words (`Env::rng_words`) of copy 0.
    pub env_rng: Vec<u64>,
    /// Those of copies 1.. with `num_envs > 1`.
    #[serde(default)]
    pub other_env_rngs: Vec<Vec<u64>>,
    /// Transitions not yet used by an update (only with `update_every > 0`).
    pub buffer: Buffer,
    /// Returns of all completed episodes (for moving averages across a resume).
    pub returns: Vec<f64>,
    pub skipped_updates: u64,
    pub cpu_s: f64,
    pub wall_s: f64,
    /// FNV-1a 64 (hex) of the circuit source the agent trained (empty for an MLP policy, and
    /// in checkpoints written before it was recorded): `--resume` and `eval` refuse a circuit
    /// whose hash differs.
    #[serde(default)]
    pub circuit_hash: String,
    /// The actor's parameters by the circuit's param names (row-major values), the parameter
    /// file `cvc run --params` / `cvc grad --params` read (see [`crate::ir::params`]); empty
    /// for an MLP policy.
    #[serde(default)]
    pub params: crate::ir::params::NamedParams,
    /// The generator of a shot-limited policy's measurement outcomes (absent without shots).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shot_rng: Option<ChaChaState>,
}

#[derive(Serialize, Deserialize)]
struct FileRepr {
    format: String,
    version: u32,
    /// FNV-1a 64 of the compact JSON of `state`, hex.
    checksum: String,
    state: AgentState,
}

/// FNV-1a, 64-bit.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> CheckpointError + '_ {
    move |error| CheckpointError::Io {
        path: path.to_path_buf(),
        error,
    }
}

fn corrupt(path: &Path, reason: impl ToString) -> CheckpointError {
    CheckpointError::Corrupt {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// Write `state` to `path` atomically: a reader sees the old file or the complete new one.
pub fn save(path: &Path, state: &AgentState) -> Result<(), CheckpointError> {
    // JSON has no NaN/inf (serde_json would write `null`): a non-finite value must never be
    // persisted; the trainer skips such updates, so this is a last line of defence.
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    for (what, ok) in [
        ("actor parameters", finite(&state.actor_params)),
        ("distribution parameters", finite(&state.dist_params)),
        ("critic parameters", finite(&state.critic_params)),
        (
            "actor optimiser state",
            finite(&state.actor_opt.m) && finite(&state.actor_opt.v),
        ),
        (
            "critic optimiser state",
            finite(&state.critic_opt.m) && finite(&state.critic_opt.v),
        ),
        (
            "buffered transitions",
            finite(&state.buffer.obs)
                && finite(&state.buffer.next_obs)
                && finite(&state.buffer.actions)
                && finite(&state.buffer.records),
        ),
        ("returns", finite(&state.returns)),
    ] {
        if !ok {
            return Err(CheckpointError::NonFinite {
                path: path.to_path_buf(),
                what,
            });
        }
    }
    let body = serde_json::to_string(state).map_err(|e| corrupt(path, e))?;
    let file = FileRepr {
        format: FORMAT.into(),
        version: VERSION,
        checksum: format!("{:016x}", fnv1a64(body.as_bytes())),
        state: state.clone(),
    };
    let text = serde_json::to_string(&file).map_err(|e| corrupt(path, e))?;
    let tmp = path.with_extension("json.tmp");
    {
        let mut f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
        f.write_all(text.as_bytes()).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(io_err(path))?;
    // Make the rename itself durable.
    if let Some(dir) = path.parent() {
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// The compact JSON of `state` inside a file written by `save`: `state` is the last field,
/// so it runs from after its key to the closing brace of the file object.
fn state_text(text: &str) -> Option<&str> {
    let key = "\"state\":";
    let start = text.find(key)? + key.len();
    let end = text.trim_end().strip_suffix('}')?.len();
    text.get(start..end)
}

/// Read and verify a checkpoint.
pub fn load(path: &Path) -> Result<AgentState, CheckpointError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| corrupt(path, e))?;
    if v.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
        return Err(corrupt(path, format!("missing `format: \"{FORMAT}\"`")));
    }
    let found = v.get("version").and_then(|f| f.as_u64()).unwrap_or(0);
    if found != u64::from(VERSION) {
        return Err(CheckpointError::Version {
            path: path.to_path_buf(),
            found,
        });
    }
    let file: FileRepr = serde_json::from_value(v).map_err(|e| corrupt(path, e))?;
    // The checksum covers the state's bytes as `save` wrote them (the text after `"state":`).
    // Files from before a field was added re-serialise differently, so the bytes are what
    // is checked; re-serialising the parsed state is the fallback for hand-reformatted files.
    let raw = state_text(&text);
    let sum_raw = raw.map(|r| format!("{:016x}", fnv1a64(r.as_bytes())));
    let body = serde_json::to_string(&file.state).map_err(|e| corrupt(path, e))?;
    let sum = format!("{:016x}", fnv1a64(body.as_bytes()));
    if sum_raw.as_deref() != Some(file.checksum.as_str()) && sum != file.checksum {
        return Err(corrupt(
            path,
            format!(
                "checksum mismatch (stored {}, computed {sum})",
                file.checksum
            ),
        ));
    }
    Ok(file.state)
}
