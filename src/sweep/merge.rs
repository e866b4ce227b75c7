//! Merging a sweep: every finished trial's agents, numbered by their place in their cell, into
//! one row per cell (mean ± std of the final MA20 over the kept agents, episodes and steps to
//! the environment's reward threshold, kept agents, CPU time) as Markdown and CSV, a per-agent
//! CSV, and each cell's learning-curve figure (the report's). Rows follow the plan's order and
//! agents their numbers, so the output does not depend on which engine ran the trials or in
//! which order they finished; only the CPU columns (last in each CSV) are measurements.

use super::plan::{load_plan, Trial};
use super::state::is_done;
use super::{io, read_text, SweepError};
use crate::report::run::{self as report_run, mean_std, AgentCurve, Run, RunSummary};
use crate::report::{plot, slug};
use crate::rl::config::Filter;
use crate::rl::log::Summary;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One agent of a merged cell.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentRecord {
    /// Its number in the cell (agent k is seeded `agent_seed(seed, k)`).
    pub agent: usize,
    pub seed: u64,
    pub final_ma20: f64,
    /// First episode whose 20-episode mean return reaches the threshold.
    pub first_ma_threshold: Option<usize>,
    /// Environment steps up to and including that episode.
    pub steps_to_threshold: Option<u64>,
    pub kept: bool,
    pub cpu_s: f64,
    pub curve: AgentCurve,
}

/// The agents of one `cvc train` run directory and its environment.
#[derive(Clone, Debug)]
pub struct RunAgents {
    pub env: String,
    pub threshold: Option<f64>,
    pub filter: Filter,
    pub agents: Vec<AgentRecord>,
}

/// Episode lengths of an `episodes.csv` (its `length` column).
fn lengths(path: &Path) -> Result<Vec<u64>, SweepError> {
    let text = read_text(path)?;
    let mut lines = text.lines();
    let bad = |msg: String| SweepError::Corrupt {
        path: path.to_path_buf(),
        msg,
    };
    let header = lines.next().unwrap_or("");
    let col = header
        .split(',')
        .position(|c| c.trim() == "length")
        .ok_or_else(|| bad("no `length` column".into()))?;
    lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            l.split(',')
                .nth(col)
                .and_then(|v| v.trim().parse().ok())
                .ok_or_else(|| bad(format!("line {}: bad length", i + 2)))
        })
        .collect()
}

/// Reads a finished `cvc train` run directory, numbering its agents from `first_agent`.
pub fn load_run_agents(run: &Path, first_agent: usize) -> Result<RunAgents, SweepError> {
    let spath = run.join("summary.json");
    let summary: Summary =
        serde_json::from_str(&read_text(&spath)?).map_err(|e| SweepError::Corrupt {
            path: spath.clone(),
            msg: e.to_string(),
        })?;
    let curves = report_run::load_run(run)?.agents;
    let mut agents = Vec::with_capacity(summary.agents_summary.len());
    for a in &summary.agents_summary {
        let mut curve = curves
            .iter()
            .find(|c| c.agent == a.agent)
            .cloned()
            .ok_or_else(|| SweepError::Corrupt {
                path: spath.clone(),
                msg: format!("agent {} has no episodes.csv", a.agent),
            })?;
        let lens = lengths(
            &run.join(format!("agent_{:03}", a.agent))
                .join("episodes.csv"),
        )?;
        let steps_to_threshold = a
            .first_ma_threshold
            .map(|e| lens.iter().take(e).sum::<u64>());
        curve.agent += first_agent;
        agents.push(AgentRecord {
            agent: first_agent + a.agent,
            seed: a.seed,
            final_ma20: a.final_ma20,
            first_ma_threshold: a.first_ma_threshold,
            steps_to_threshold,
            kept: a.kept,
            cpu_s: a.cpu_s,
            curve,
        });
    }
    Ok(RunAgents {
        env: summary.env,
        threshold: summary.reward_threshold,
        filter: summary.filter,
        agents,
    })
}

/// One row of the merged table.
#[derive(Clone, Debug, PartialEq)]
pub struct CellRow {
    pub label: String,
    pub coords: Vec<(String, String)>,
    pub env: String,
    pub threshold: Option<f64>,
    /// Agents the plan has for the cell, and those whose trial is done.
    pub agents_planned: usize,
    pub agents_done: usize,
    pub kept: usize,
    /// Mean and population std over the kept agents of their final MA20.
    pub final_ma20: (f64, f64),
    /// Kept agents whose MA20 reached the threshold.
    pub reached: usize,
    /// Mean and std over those agents of the first episode / step count at the threshold.
    pub episodes_to_threshold: Option<(f64, f64)>,
    pub steps_to_threshold: Option<(f64, f64)>,
    /// Mean over the done agents of their CPU seconds (kept or not: all cost time).
    pub cpu_s: f64,
}

/// The row of a cell from its agents (in any order).
pub fn cell_row(
    label: &str,
    coords: &[(String, String)],
    agents_planned: usize,
    env: &str,
    threshold: Option<f64>,
    agents: &[AgentRecord],
) -> CellRow {
    let kept: Vec<&AgentRecord> = agents.iter().filter(|a| a.kept).collect();
    let ma: Vec<f64> = kept.iter().map(|a| a.final_ma20).collect();
    let eps: Vec<f64> = kept
        .iter()
        .filter_map(|a| a.first_ma_threshold.map(|e| e as f64))
        .collect();
    let steps: Vec<f64> = kept
        .iter()
        .filter_map(|a| a.steps_to_threshold.map(|s| s as f64))
        .collect();
    let cpu: Vec<f64> = agents.iter().map(|a| a.cpu_s).collect();
    let some = |v: &[f64]| (!v.is_empty()).then(|| mean_std(v));
    CellRow {
        label: label.to_string(),
        coords: coords.to_vec(),
        env: env.to_string(),
        threshold,
        agents_planned,
        agents_done: agents.len(),
        kept: kept.len(),
        final_ma20: mean_std(&ma),
        reached: eps.len(),
        episodes_to_threshold: some(&eps),
        steps_to_threshold: some(&steps),
        cpu_s: mean_std(&cpu).0,
    }
}

/// What `merge` produced.
#[derive(Clone, Debug, Default)]
pub struct MergeOutput {
    pub rows: Vec<CellRow>,
    /// (cell, agent) records, in plan order and agent number.
    pub agents: Vec<(usize, AgentRecord)>,
    /// The Markdown table (also `table.md`).
    pub markdown: String,
    pub files: Vec<PathBuf>,
}

fn pm(v: Option<(f64, f64)>, digits: usize) -> String {
    match v {
        Some((m, s)) if m.is_finite() => format!("{m:.digits$} ± {s:.digits$}"),
        _ => "—".into(),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt_num<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// The table as Markdown.
pub fn markdown(name: &str, rows: &[CellRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Sweep `{name}`\n");
    let _ = writeln!(
        s,
        "| cell | environment | agents | kept | final MA20 (kept: mean ± std) | kept agents at the threshold | episodes to it | steps to it | CPU s / agent |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let agents = if r.agents_done == r.agents_planned {
            r.agents_done.to_string()
        } else {
            format!("{} of {}", r.agents_done, r.agents_planned)
        };
        let ma = pm((r.kept > 0).then_some(r.final_ma20), 1);
        let reach = match r.threshold {
            Some(t) => format!("{} of {} (≥ {t})", r.reached, r.kept),
            None => "no threshold".into(),
        };
        let cpu = if r.agents_done > 0 {
            format!("{:.2}", r.cpu_s)
        } else {
            "—".into()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {agents} | {} | {ma} | {reach} | {} | {} | {cpu} |",
            r.label,
            r.env,
            r.kept,
            pm(r.episodes_to_threshold, 1),
            pm(r.steps_to_threshold, 0),
        );
    }
    s
}

/// The table as CSV: the cell, its axis values, then the numbers; CPU last.
pub fn table_csv(rows: &[CellRow]) -> String {
    let mut s = String::from("cell");
    if let Some(r) = rows.first() {
        for (axis, _) in &r.coords {
            s.push(',');
            s.push_str(&csv_field(axis));
        }
    }
    s.push_str(",environment,threshold,agents_planned,agents_done,kept,final_ma20_mean,final_ma20_std,reached,episodes_to_threshold_mean,episodes_to_threshold_std,steps_to_threshold_mean,steps_to_threshold_std,cpu_s_mean\n");
    for r in rows {
        let mut line = csv_field(&r.label);
        for (_, v) in &r.coords {
            line.push(',');
            line.push_str(&csv_field(v));
        }
        let (m, sd) = r.final_ma20;
        let _ = write!(
            line,
            ",{},{},{},{},{},{m},{sd},{},{},{},{},{},{}",
            csv_field(&r.env),
            opt_num(r.threshold),
            r.agents_planned,
            r.agents_done,
            r.kept,
            r.reached,
            opt_num(r.episodes_to_threshold.map(|v| v.0)),
            opt_num(r.episodes_to_threshold.map(|v| v.1)),
            opt_num(r.steps_to_threshold.map(|v| v.0)),
            opt_num(r.steps_to_threshold.map(|v| v.1)),
            r.cpu_s
        );
        s.push_str(&line);
        s.push('\n');
    }
    s
}

/// Every agent: cell, number, seed, results; CPU last.
pub fn agents_csv(rows: &[CellRow], agents: &[(usize, AgentRecord)]) -> String {
    let mut s = String::from(
        "cell,agent,seed,final_ma20,first_ma_threshold,steps_to_threshold,kept,episodes,cpu_s\n",
    );
    for (c, a) in agents {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            csv_field(&rows[*c].label),
            a.agent,
            a.seed,
            a.final_ma20,
            opt_num(a.first_ma_threshold),
            opt_num(a.steps_to_threshold),
            a.kept,
            a.curve.returns.len(),
            a.cpu_s
        );
    }
    s
}

fn write(path: &Path, bytes: &[u8], out: &mut MergeOutput) -> Result<(), SweepError> {
    std::fs::write(path, bytes).map_err(io(path))?;
    out.files.push(path.to_path_buf());
    Ok(())
}

/// The learning-curve figure of one cell (the report's run figure over its agents).
fn cell_figure(
    row: &CellRow,
    filter: Filter,
    agents: &[AgentRecord],
) -> Result<plot::Figure, SweepError> {
    let run = Run {
        dir: PathBuf::new(),
        label: row.label.clone(),
        env: row.env.clone(),
        threshold: row.threshold,
        summary: RunSummary::default(),
        agents: agents.iter().map(|a| a.curve.clone()).collect(),
    };
    let f = match filter {
        Filter::None => report_run::Filter::None,
        Filter::Paper => report_run::Filter::PAPER,
    };
    Ok(plot::run_figure(&report_run::run_stats(&run, f, 20))?)
}

/// Merges the finished trials of the sweep in `dir` into `out_dir`: `table.md`, `table.csv`,
/// `agents.csv` and `<cell>.svg/.png` per cell with finished agents.
pub fn merge(dir: &Path, out_dir: &Path, figures: bool) -> Result<MergeOutput, SweepError> {
    let trials = load_plan(dir)?;
    let name = std::fs::read_to_string(dir.join("sweep.toml"))
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| t.get("name").and_then(|v| v.as_str()).map(str::to_string))
        .unwrap_or_else(|| {
            dir.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        });
    let cells = trials.iter().map(|t| t.cell + 1).max().unwrap_or(0);
    let mut per_cell: Vec<Vec<&Trial>> = vec![Vec::new(); cells];
    for t in &trials {
        per_cell[t.cell].push(t);
    }
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let mut out = MergeOutput::default();
    let mut used = std::collections::HashSet::new();
    for (c, ts) in per_cell.iter().enumerate() {
        let Some(first) = ts.first() else { continue };
        let planned: usize = ts.iter().map(|t| t.agents).sum();
        let mut agents = Vec::new();
        let (mut env, mut threshold) = (first.config.env.clone(), None);
        for t in ts {
            if !is_done(dir, t) {
                continue;
            }
            let r = load_run_agents(&t.run_dir(dir), t.first_agent)?;
            env = r.env;
            threshold = r.threshold;
            agents.extend(r.agents);
        }
        agents.sort_by_key(|a| a.agent);
        let row = cell_row(
            &first.cell_label,
            &first.coords,
            planned,
            &env,
            threshold,
            &agents,
        );
        if figures && !agents.is_empty() {
            let mut base = slug(&row.label);
            let mut k = 2;
            while !used.insert(base.clone()) {
                base = format!("{}_{k}", slug(&row.label));
                k += 1;
            }
            let fig = cell_figure(&row, first.config.filter, &agents)?;
            write(
                &out_dir.join(format!("{base}.svg")),
                fig.svg.as_bytes(),
                &mut out,
            )?;
            write(&out_dir.join(format!("{base}.png")), &fig.png, &mut out)?;
        }
        out.agents.extend(agents.into_iter().map(|a| (c, a)));
        out.rows.push(row);
    }
    out.markdown = markdown(&name, &out.rows);
    let md = out.markdown.clone();
    write(&out_dir.join("table.md"), md.as_bytes(), &mut out)?;
    let csv = table_csv(&out.rows);
    write(&out_dir.join("table.csv"), csv.as_bytes(), &mut out)?;
    let acsv = agents_csv(&out.rows, &out.agents);
    write(&out_dir.join("agents.csv"), acsv.as_bytes(), &mut out)?;
    Ok(out)
}
