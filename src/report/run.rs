//! Reading `cvc train` run directories (summary.json + agent_NNN/episodes.csv) and the
//! statistics the report shows: moving averages, the paper's agent filter, across-agent bands,
//! the environment's reward threshold.

use super::ReportError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// `RUN/summary.json` as written by `cvc train`. Every field is optional so that a report can
/// still be drawn from a run that is incomplete or written by an older trainer.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct RunSummary {
    #[serde(default)]
    pub label: Option<String>,
    #[serde(default)]
    pub policy: Option<String>,
    #[serde(default)]
    pub agents: Option<usize>,
    #[serde(default)]
    pub episodes: Option<usize>,
    #[serde(default)]
    pub seed: Option<u64>,
    /// The environment's gymnasium id (absent in runs of older trainers: CartPole-v0).
    #[serde(default)]
    pub env: Option<String>,
    /// Its reward threshold; `null` when the environment has none.
    #[serde(default)]
    pub reward_threshold: Option<f64>,
    #[serde(default)]
    pub agents_summary: Vec<AgentSummary>,
}

/// The environment of runs whose summary does not say (older trainers trained only it).
pub const LEGACY_ENV: &str = "CartPole-v0";
/// gymnasium's reward threshold of CartPole-v0, for those runs.
pub const LEGACY_THRESHOLD: f64 = 195.0;

/// One entry of `agents_summary`.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct AgentSummary {
    #[serde(default)]
    pub agent: Option<usize>,
    #[serde(default)]
    pub seed: Option<u64>,
    #[serde(default)]
    pub final_ma20: Option<f64>,
    #[serde(default, alias = "first_ma_195")]
    pub first_ma_threshold: Option<usize>,
    #[serde(default)]
    pub cpu_s: Option<f64>,
    #[serde(default)]
    pub wall_s: Option<f64>,
    #[serde(default)]
    pub skipped_updates: Option<u64>,
}

/// One agent's learning curve, from its `episodes.csv` (rows in episode order).
#[derive(Clone, Debug, PartialEq)]
pub struct AgentCurve {
    /// The number in the directory name `agent_NNN`.
    pub agent: usize,
    /// Episode numbers as written (normally 1, 2, ...).
    pub episodes: Vec<usize>,
    pub returns: Vec<f64>,
    /// Cumulative CPU seconds of this agent after each episode.
    pub cpu_s: Vec<f64>,
    /// Cumulative wall seconds of this agent after each episode.
    pub wall_s: Vec<f64>,
}

/// A whole run directory.
#[derive(Clone, Debug)]
pub struct Run {
    pub dir: PathBuf,
    /// `summary.json`'s label, else the directory name.
    pub label: String,
    /// The environment's id (`LEGACY_ENV` for runs that do not record it).
    pub env: String,
    /// The average return counted as solved (the dashed line, the tables' "reaches" rows);
    /// `None` when the environment has none.
    pub threshold: Option<f64>,
    pub summary: RunSummary,
    /// Sorted by agent number.
    pub agents: Vec<AgentCurve>,
}

/// Reads a run directory. A missing `summary.json` is allowed (the label is then the directory
/// name); a run without any `agent_*/episodes.csv` is an error.
pub fn load_run(dir: &Path) -> Result<Run, ReportError> {
    let summary_path = dir.join("summary.json");
    let summary: RunSummary = if summary_path.exists() {
        let text = read(&summary_path)?;
        serde_json::from_str(&text).map_err(|e| ReportError::Json {
            path: summary_path.clone(),
            source: e,
        })?
    } else {
        RunSummary::default()
    };
    let entries = std::fs::read_dir(dir).map_err(|e| ReportError::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut agent_dirs = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| ReportError::Io {
            path: dir.to_path_buf(),
            source: e,
        })?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(num) = name.strip_prefix("agent_") {
            if let Ok(n) = num.parse::<usize>() {
                let csv = entry.path().join("episodes.csv");
                if csv.exists() {
                    agent_dirs.push((n, csv));
                }
            }
        }
    }
    agent_dirs.sort();
    if agent_dirs.is_empty() {
        return Err(ReportError::NoAgents(dir.to_path_buf()));
    }
    let mut agents = Vec::with_capacity(agent_dirs.len());
    for (n, csv) in agent_dirs {
        let text = read(&csv)?;
        agents.push(
            parse_episodes_csv(n, &text).map_err(|(line, msg)| ReportError::Csv {
                path: csv.clone(),
                line,
                msg,
            })?,
        );
    }
    let label = summary.label.clone().unwrap_or_else(|| {
        dir.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| dir.display().to_string())
    });
    let (env, threshold) = match &summary.env {
        Some(env) => (env.clone(), summary.reward_threshold),
        None => (LEGACY_ENV.to_string(), Some(LEGACY_THRESHOLD)),
    };
    Ok(Run {
        dir: dir.to_path_buf(),
        label,
        env,
        threshold,
        summary,
        agents,
    })
}

fn read(path: &Path) -> Result<String, ReportError> {
    std::fs::read_to_string(path).map_err(|e| ReportError::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// Parses `episodes.csv`. Columns are found by header name, so extra or reordered columns are
/// fine; `episode` and `return` are required, `cpu_s` / `wall_s` default to 0 when absent or
/// empty. Errors carry the 1-based line number.
pub fn parse_episodes_csv(agent: usize, text: &str) -> Result<AgentCurve, (usize, String)> {
    let mut lines = text.lines().enumerate();
    let header = loop {
        match lines.next() {
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((_, l)) => break l,
            None => return Err((1, "empty file (no header)".into())),
        }
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |name: &str| cols.iter().position(|c| *c == name);
    let ep_col = find("episode").ok_or((1, "no `episode` column".to_string()))?;
    let ret_col = find("return").ok_or((1, "no `return` column".to_string()))?;
    let cpu_col = find("cpu_s");
    let wall_col = find("wall_s");
    let mut curve = AgentCurve {
        agent,
        episodes: Vec::new(),
        returns: Vec::new(),
        cpu_s: Vec::new(),
        wall_s: Vec::new(),
    };
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |col: usize| fields.get(col).copied().unwrap_or("");
        let lineno = i + 1;
        let ep: usize = get(ep_col)
            .parse()
            .map_err(|_| (lineno, format!("bad episode number `{}`", get(ep_col))))?;
        let ret: f64 = get(ret_col)
            .parse()
            .map_err(|_| (lineno, format!("bad return `{}`", get(ret_col))))?;
        if !ret.is_finite() {
            return Err((lineno, format!("non-finite return `{}`", get(ret_col))));
        }
        let opt = |col: Option<usize>, name: &str| -> Result<f64, (usize, String)> {
            match col.map(get) {
                None | Some("") => Ok(0.0),
                Some(s) => s.parse().map_err(|_| (lineno, format!("bad {name} `{s}`"))),
            }
        };
        curve.episodes.push(ep);
        curve.returns.push(ret);
        curve.cpu_s.push(opt(cpu_col, "cpu_s")?);
        curve.wall_s.push(opt(wall_col, "wall_s")?);
    }
    if curve.returns.is_empty() {
        return Err((1, "no episode rows".into()));
    }
    Ok(curve)
}

/// Trailing moving average and moving (population) standard deviation of `xs` over `window`
/// episodes: entry t uses xs[t+1-window ..= t], or xs[0 ..= t] while fewer than `window`
/// episodes exist (so the curve starts at episode 1, as the paper's figure does).
pub fn moving_stats(xs: &[f64], window: usize) -> (Vec<f64>, Vec<f64>) {
    let window = window.max(1);
    let mut ma = Vec::with_capacity(xs.len());
    let mut sd = Vec::with_capacity(xs.len());
    for t in 0..xs.len() {
        let lo = (t + 1).saturating_sub(window);
        let (m, s) = mean_std(&xs[lo..=t]);
        ma.push(m);
        sd.push(s);
    }
    (ma, sd)
}

/// Mean and population standard deviation (ddof = 0, as numpy's default).
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// Which agents enter the figure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Filter {
    /// Keep every agent.
    None,
    /// The paper's protocol: drop an agent whose first-episode return is above `initial_max`
    /// (it started lucky), and one whose return at episode `at` is below `min_at` (it did not
    /// learn). An agent with fewer than `at` episodes is judged on the first criterion only.
    /// Same reading as the trainer's `kept` flag in summary.json (src/rl/log.rs).
    Paper {
        at: usize,
        min_at: f64,
        initial_max: f64,
    },
}

impl Filter {
    /// The paper's numbers: reward 100 at episode 500, initial reward 100.
    pub const PAPER: Filter = Filter::Paper {
        at: 500,
        min_at: 100.0,
        initial_max: 100.0,
    };
}

/// Why an agent was dropped, or `None` if kept.
pub fn filter_reason(agent: &AgentCurve, filter: Filter) -> Option<String> {
    match filter {
        Filter::None => None,
        Filter::Paper {
            at,
            min_at,
            initial_max,
        } => {
            let first = *agent.returns.first()?;
            if first > initial_max {
                return Some(format!("initial return {first:.0} > {initial_max:.0}"));
            }
            match agent.returns.get(at.wrapping_sub(1)) {
                Some(&v) if v < min_at => {
                    Some(format!("return {v:.0} < {min_at:.0} at episode {at}"))
                }
                _ => None,
            }
        }
    }
}

/// Per-episode mean and standard deviation across a set of curves (each a per-episode series).
/// Episode t uses the curves that reach episode t; the result is as long as the longest curve.
pub fn across_mean_std(curves: &[&[f64]]) -> (Vec<f64>, Vec<f64>) {
    let len = curves.iter().map(|c| c.len()).max().unwrap_or(0);
    let mut mean = Vec::with_capacity(len);
    let mut sd = Vec::with_capacity(len);
    let mut col = Vec::with_capacity(curves.len());
    for t in 0..len {
        col.clear();
        col.extend(curves.iter().filter_map(|c| c.get(t).copied()));
        let (m, s) = mean_std(&col);
        mean.push(m);
        sd.push(s);
    }
    (mean, sd)
}

/// First 0-based index from which `xs[t] >= threshold` holds to the end, if any.
pub fn first_reach_and_stay(xs: &[f64], threshold: f64) -> Option<usize> {
    let last_below = xs.iter().rposition(|&x| x < threshold);
    match last_below {
        None if xs.is_empty() => None,
        None => Some(0),
        Some(i) if i + 1 < xs.len() => Some(i + 1),
        Some(_) => None,
    }
}

/// A run with the filter applied and the statistics the plots and table need.
#[derive(Clone, Debug)]
pub struct RunStats {
    pub label: String,
    pub window: usize,
    /// The run's reward threshold (see [`Run::threshold`]).
    pub threshold: Option<f64>,
    /// Why the requested filter was not applied (the paper's filter off CartPole).
    pub filter_note: Option<String>,
    /// Indices into `Run::agents` of the kept agents.
    pub kept: Vec<usize>,
    /// (agent number, reason) of the dropped agents.
    pub dropped: Vec<(usize, String)>,
    /// Per-episode mean and std of the raw returns of the kept agents.
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    /// Per kept agent (same order as `kept`): moving average and moving std.
    pub agent_ma: Vec<(Vec<f64>, Vec<f64>)>,
}

/// Whether the paper's filter (returns 100 at episodes 1 and 500) means anything on `env`:
/// CartPole, native or bridged.
pub fn paper_filter_applies(env: &str) -> bool {
    matches!(
        env.strip_prefix("gym:").unwrap_or(env),
        "CartPole-v0" | "CartPole-v1"
    )
}

/// The run with `filter` applied and its statistics. The paper's filter is defined for
/// CartPole only; on another environment every agent is kept and `filter_note` says why.
pub fn run_stats(run: &Run, filter: Filter, window: usize) -> RunStats {
    let (filter, filter_note) = match filter {
        Filter::Paper { .. } if !paper_filter_applies(&run.env) => (
            Filter::None,
            Some(format!(
                "the paper's filter is defined for CartPole; on {} every agent is kept",
                run.env
            )),
        ),
        f => (f, None),
    };
    let mut kept = Vec::new();
    let mut dropped = Vec::new();
    for (i, a) in run.agents.iter().enumerate() {
        match filter_reason(a, filter) {
            None => kept.push(i),
            Some(r) => dropped.push((a.agent, r)),
        }
    }
    let curves: Vec<&[f64]> = kept
        .iter()
        .map(|&i| run.agents[i].returns.as_slice())
        .collect();
    let (mean, std) = across_mean_std(&curves);
    let agent_ma = kept
        .iter()
        .map(|&i| moving_stats(&run.agents[i].returns, window))
        .collect();
    RunStats {
        label: run.label.clone(),
        window,
        threshold: run.threshold,
        filter_note,
        kept,
        dropped,
        mean,
        std,
        agent_ma,
    }
}
