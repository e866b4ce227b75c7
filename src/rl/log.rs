//! Run logs: the per-agent `episodes.csv` (one row per episode) and `summary.json`
//! (moving averages, the first episode at the environment's reward threshold, timings, the
//! paper's agent filter).

use super::config::Filter;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};
use std::path::Path;

/// Header of `agent_NNN/episodes.csv` (a report helper relies on it).
pub const CSV_HEADER: &str = "episode,return,length,policy_loss,value_loss,entropy,approx_kl,clip_fraction,mean_state_norm,skipped_updates,wall_s,cpu_s";

/// One CSV row. Loss fields are `None` when no update happened in the episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRow {
    /// 1-based episode number.
    pub episode: usize,
    pub ret: f64,
    pub length: usize,
    pub policy_loss: Option<f64>,
    pub value_loss: Option<f64>,
    pub entropy: Option<f64>,
    pub approx_kl: Option<f64>,
    pub clip_fraction: Option<f64>,
    pub mean_state_norm: Option<f64>,
    /// Minibatch steps skipped (non-finite) during this episode's updates.
    pub skipped_updates: u64,
    /// Seconds since the agent started (cumulative across resumes).
    pub wall_s: f64,
    pub cpu_s: f64,
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_default()
}

impl EpisodeRow {
    /// CSV line without the newline. Floats print in Rust's shortest round-trip form.
    pub fn to_csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{:.6},{:.6}",
            self.episode,
            self.ret,
            self.length,
            opt(self.policy_loss),
            opt(self.value_loss),
            opt(self.entropy),
            opt(self.approx_kl),
            opt(self.clip_fraction),
            opt(self.mean_state_norm),
            self.skipped_updates,
            self.wall_s,
            self.cpu_s
        )
    }
}

/// Append-only CSV writer, flushed after every row so an interrupted run keeps its rows.
pub struct CsvLog {
    file: std::io::BufWriter<std::fs::File>,
}

impl CsvLog {
    /// Create (truncate) the file and write the header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(file, "{CSV_HEADER}")?;
        file.flush()?;
        Ok(CsvLog { file })
    }

    /// Keep the header and the rows covered by the checkpoint we resume from (one per return
    /// in `returns`), then append after them. Each kept row must be the one training wrote
    /// for its episode (its number, the checkpoint's return for it bit for bit, every field
    /// present), so a garbled row is refused rather than carried into the resumed run.
    pub fn resume(path: &Path, returns: &[f64]) -> std::io::Result<Self> {
        let rows = returns.len();
        let f = std::fs::File::open(path)?;
        let mut kept = Vec::with_capacity(rows.min(1 << 16) + 1);
        for line in std::io::BufReader::new(f).lines().take(rows + 1) {
            kept.push(line?);
        }
        let invalid = |why: String| std::io::Error::new(std::io::ErrorKind::InvalidData, why);
        if kept.first().map(String::as_str) != Some(CSV_HEADER) || kept.len() < rows + 1 {
            return Err(invalid(format!(
                "expected the header and {rows} rows covered by the checkpoint"
            )));
        }
        let fields = CSV_HEADER.split(',').count();
        for (i, line) in kept.iter().enumerate().skip(1) {
            let cols: Vec<&str> = line.split(',').collect();
            let episode_ok = cols.first().and_then(|c| c.parse::<usize>().ok()) == Some(i);
            let return_ok = cols
                .get(1)
                .and_then(|c| c.parse::<f64>().ok())
                .is_some_and(|r| r.to_bits() == returns[i - 1].to_bits());
            if cols.len() != fields || !episode_ok || !return_ok {
                return Err(invalid(format!(
                    "line {}: not the row training wrote for episode {i} (expected {fields} \
                     fields starting `{i},{}`); the log is corrupt",
                    i + 1,
                    returns[i - 1]
                )));
            }
        }
        let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
        for l in &kept {
            writeln!(file, "{l}")?;
        }
        file.flush()?;
        Ok(CsvLog { file })
    }

    pub fn write(&mut self, row: &EpisodeRow) -> std::io::Result<()> {
        writeln!(self.file, "{}", row.to_csv())?;
        self.file.flush()
    }
}

/// Per-agent entry of `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentSummary {
    pub agent: usize,
    pub seed: u64,
    /// Mean return of the last 20 episodes (fewer if the run is shorter).
    pub final_ma20: f64,
    /// First episode (1-based) at which the mean of the last 20 returns reaches the
    /// environment's reward threshold (`None`: never, or the environment has none).
    #[serde(alias = "first_ma_195")]
    pub first_ma_threshold: Option<usize>,
    pub cpu_s: f64,
    pub wall_s: f64,
    pub skipped_updates: u64,
    /// Survives the run's filter (always true with `filter = "none"`).
    pub kept: bool,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub label: String,
    pub policy: String,
    /// The environment's gymnasium id.
    #[serde(default)]
    pub env: String,
    /// Its reward threshold ("solved" level), where it has one.
    #[serde(default)]
    pub reward_threshold: Option<f64>,
    pub agents: usize,
    pub episodes: usize,
    pub seed: u64,
    pub filter: Filter,
    pub agents_summary: Vec<AgentSummary>,
}

/// Trailing moving average with window `w` at every episode (shorter windows at the start).
pub fn moving_average(returns: &[f64], w: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(returns.len());
    let mut s = 0.0;
    for i in 0..returns.len() {
        s += returns[i];
        if i >= w {
            s -= returns[i - w];
        }
        out.push(s / (i + 1).min(w) as f64);
    }
    out
}

/// Mean of the last `w` values (all of them if fewer; 0 if empty).
pub fn tail_mean(v: &[f64], w: usize) -> f64 {
    let t = &v[v.len().saturating_sub(w)..];
    if t.is_empty() {
        0.0
    } else {
        t.iter().sum::<f64>() / t.len() as f64
    }
}

/// First 1-based episode whose full 20-episode window averages at least `threshold`.
pub fn first_ma_at_least(returns: &[f64], threshold: f64) -> Option<usize> {
    if returns.len() < 20 {
        return None;
    }
    (19..returns.len())
        .find(|&i| returns[i + 1 - 20..=i].iter().sum::<f64>() / 20.0 >= threshold)
        .map(|i| i + 1)
}

/// The paper's filter: drop agents below 100 at episode 500, or above 100 at episode 1.
/// An agent with fewer than 500 episodes is judged on the first criterion only.
pub fn paper_filter_keeps(returns: &[f64]) -> bool {
    let first_ok = returns.first().is_none_or(|&r| r <= 100.0);
    let at500_ok = returns.get(499).is_none_or(|&r| r >= 100.0);
    first_ok && at500_ok
}
