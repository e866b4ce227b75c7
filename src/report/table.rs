//! The per-run summary table (Markdown, also printed on the terminal): kept agents, episode at
//! which the moving average first reaches the environment's reward threshold and stays, mean
//! return at fixed episodes, CPU cost.

use super::run::{first_reach_and_stay, mean_std, moving_stats, Run, RunStats};
use std::fmt::Write as _;

/// Episodes at which the table reports the mean return.
pub const CHECKPOINTS: [usize; 5] = [100, 200, 300, 500, 1000];

/// The numbers of one run's table.
#[derive(Clone, Debug, PartialEq)]
pub struct RunTable {
    pub label: String,
    pub policy: Option<String>,
    pub env: String,
    /// The environment's reward threshold (`None`: it has none, and the "reaches" rows say so).
    pub threshold: Option<f64>,
    /// Why the requested filter was not applied, if it was not.
    pub filter_note: Option<String>,
    pub agents: usize,
    pub kept: usize,
    /// (agent number, reason).
    pub dropped: Vec<(usize, String)>,
    pub episodes: usize,
    /// 1-based episode from which the MA of the kept agents' mean return stays at or above
    /// the threshold.
    pub mean_ma_threshold: Option<usize>,
    /// Per kept agent, 1-based episode from which its own MA stays at or above the threshold.
    pub agent_ma_threshold: Vec<Option<usize>>,
    /// (episode, mean, std over kept agents of the raw return, mean over kept agents of their
    /// MA) for each checkpoint the run reaches.
    pub checkpoints: Vec<(usize, f64, f64, f64)>,
    /// Mean over all agents (kept or not: all cost time) of CPU / wall seconds per 1000
    /// episodes, from each agent's cumulative counters at its last episode.
    pub cpu_per_1000: Option<f64>,
    pub wall_per_1000: Option<f64>,
}

pub fn run_table(run: &Run, stats: &RunStats) -> RunTable {
    let window = stats.window;
    let (mean_ma, _) = moving_stats(&stats.mean, window);
    let episodes = run
        .agents
        .iter()
        .map(|a| a.returns.len())
        .max()
        .unwrap_or(0);
    let mut checkpoints = Vec::new();
    for &ep in &CHECKPOINTS {
        let t = ep - 1;
        let raw: Vec<f64> = stats
            .kept
            .iter()
            .filter_map(|&i| run.agents[i].returns.get(t).copied())
            .collect();
        let ma: Vec<f64> = stats
            .agent_ma
            .iter()
            .filter_map(|(m, _)| m.get(t).copied())
            .collect();
        if raw.is_empty() {
            continue;
        }
        let (m, s) = mean_std(&raw);
        checkpoints.push((ep, m, s, mean_std(&ma).0));
    }
    let per_1000 = |f: fn(&super::run::AgentCurve) -> &Vec<f64>| -> Option<f64> {
        let v: Vec<f64> = run
            .agents
            .iter()
            .filter_map(|a| {
                let last = *f(a).last()?;
                (last > 0.0).then(|| last / a.returns.len() as f64 * 1000.0)
            })
            .collect();
        (!v.is_empty()).then(|| mean_std(&v).0)
    };
    let reach = |m: &[f64]| {
        stats
            .threshold
            .and_then(|th| first_reach_and_stay(m, th))
            .map(|t| t + 1)
    };
    RunTable {
        label: run.label.clone(),
        policy: run.summary.policy.clone(),
        env: run.env.clone(),
        threshold: stats.threshold,
        filter_note: stats.filter_note.clone(),
        agents: run.agents.len(),
        kept: stats.kept.len(),
        dropped: stats.dropped.clone(),
        episodes,
        mean_ma_threshold: reach(&mean_ma),
        agent_ma_threshold: stats.agent_ma.iter().map(|(m, _)| reach(m)).collect(),
        checkpoints,
        cpu_per_1000: per_1000(|a| &a.cpu_s),
        wall_per_1000: per_1000(|a| &a.wall_s),
    }
}

fn opt_ep(e: Option<usize>) -> String {
    e.map_or_else(|| "never".to_string(), |e| e.to_string())
}

impl RunTable {
    /// Markdown: a heading, a key/value table and the checkpoint table.
    pub fn to_markdown(&self, window: usize) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "## {}\n", self.label);
        let _ = writeln!(s, "| quantity | value |\n|---|---|");
        if let Some(p) = &self.policy {
            let _ = writeln!(s, "| policy | {p} |");
        }
        let _ = writeln!(s, "| environment | {} |", self.env);
        let _ = writeln!(s, "| episodes | {} |", self.episodes);
        let _ = writeln!(
            s,
            "| agents kept by the filter | {} of {} |",
            self.kept, self.agents
        );
        if !self.dropped.is_empty() {
            let list: Vec<String> = self
                .dropped
                .iter()
                .map(|(a, r)| format!("agent {a}: {r}"))
                .collect();
            let _ = writeln!(s, "| dropped | {} |", list.join("; "));
        }
        if let Some(note) = &self.filter_note {
            let _ = writeln!(s, "| filter | {note} |");
        }
        match self.threshold {
            Some(th) => {
                let _ = writeln!(
                    s,
                    "| MA{window} of the kept agents' mean return reaches {th} and stays, from episode | {} |",
                    opt_ep(self.mean_ma_threshold)
                );
                let reached: Vec<usize> =
                    self.agent_ma_threshold.iter().flatten().copied().collect();
                let median = if reached.is_empty() {
                    "—".to_string()
                } else {
                    let mut r = reached.clone();
                    r.sort_unstable();
                    r[r.len() / 2].to_string()
                };
                let _ = writeln!(
                    s,
                    "| kept agents whose own MA{window} reaches {th} and stays (median episode) | {} of {} ({median}) |",
                    reached.len(),
                    self.kept
                );
            }
            None => {
                let _ = writeln!(s, "| reward threshold | none ({} has none) |", self.env);
            }
        }
        let secs = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |x| format!("{x:.1} s"));
        let _ = writeln!(
            s,
            "| CPU time per 1000 episodes (mean over all agents) | {} |",
            secs(self.cpu_per_1000)
        );
        let _ = writeln!(
            s,
            "| wall time per 1000 episodes (mean over all agents) | {} |",
            secs(self.wall_per_1000)
        );
        let _ = writeln!(
            s,
            "\n| episode | mean return ± σ (kept agents) | mean MA{window} |\n|---:|---:|---:|"
        );
        for &(ep, m, sd, ma) in &self.checkpoints {
            let _ = writeln!(s, "| {ep} | {m:.1} ± {sd:.1} | {ma:.1} |");
        }
        s
    }
}
