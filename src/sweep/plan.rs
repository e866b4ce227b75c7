//! The plan of a sweep: its trials (one `cvc train` run of some agents of one cell), each with
//! a stable id (the FNV-1a 64 hash of its resolved `config.toml` and circuit source), written
//! as `trials.jsonl`, `commands.txt` and one directory per trial.

use super::spec::Spec;
use super::{io, read_text, write_atomic, SweepError};
use crate::rl::checkpoint::fnv1a64;
use crate::rl::config::Config;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The file name a trial's circuit is copied to (its config names it relative to the trial
/// directory, the working directory the trial runs in).
pub const TRIAL_CIRCUIT: &str = "circuit.cv";
/// The trial's `cvc train` run directory, inside the trial directory.
pub const TRIAL_RUN: &str = "run";

/// One trial: agents `first_agent .. first_agent + agents` of one cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// 16 hex digits: FNV-1a 64 of `config.toml`'s text, a NUL, and the circuit's source.
    pub id: String,
    /// Index of the cell in the grid (the plan's order).
    pub cell: usize,
    pub cell_label: String,
    /// (axis name, point) of the cell, per axis.
    pub coords: Vec<(String, String)>,
    pub first_agent: usize,
    pub agents: usize,
    /// The resolved config the trial trains (its `config.toml`).
    pub config: Config,
}

impl Trial {
    /// The trial's directory in the sweep directory `dir`.
    pub fn dir(&self, dir: &Path) -> PathBuf {
        dir.join("trials").join(&self.id)
    }
    /// Its `cvc train` run directory.
    pub fn run_dir(&self, dir: &Path) -> PathBuf {
        self.dir(dir).join(TRIAL_RUN)
    }
}

/// The trials of a spec, with the circuit source each one copies (`None`: no file; the
/// embedded default circuit or an MLP policy).
pub fn trials(spec: &Spec) -> Result<Vec<(Trial, Option<String>)>, SweepError> {
    let root = spec.root();
    let mut out = Vec::new();
    let mut seen = std::collections::HashMap::new();
    for (c, cell) in spec.cells()?.into_iter().enumerate() {
        let mut base = cell.config.clone();
        let circuit = if base.policy == "circuit" && !base.circuit.is_empty() {
            let path = root.join(&base.circuit);
            let text = read_text(&path).map_err(|e| SweepError::Spec {
                path: spec.path.clone(),
                msg: format!("cell {}: circuit: {e}", cell.label),
            })?;
            base.circuit = TRIAL_CIRCUIT.into();
            Some(text)
        } else {
            None
        };
        let mut first = 0;
        while first < spec.seeds {
            let mut config = base.clone();
            config.first_agent = first;
            config.agents = spec.agents_per_trial.min(spec.seeds - first);
            let toml = config.to_toml().map_err(|msg| SweepError::Spec {
                path: spec.path.clone(),
                msg,
            })?;
            let mut bytes = toml.into_bytes();
            bytes.push(0);
            bytes.extend_from_slice(circuit.as_deref().unwrap_or("").as_bytes());
            let id = format!("{:016x}", fnv1a64(&bytes));
            if let Some(other) = seen.insert(id.clone(), cell.label.clone()) {
                return Err(SweepError::Spec {
                    path: spec.path.clone(),
                    msg: format!(
                        "cells `{other}` and `{}` resolve to the same training run; drop one",
                        cell.label
                    ),
                });
            }
            out.push((
                Trial {
                    id,
                    cell: c,
                    cell_label: cell.label.clone(),
                    coords: cell.coords.clone(),
                    first_agent: first,
                    agents: config.agents,
                    config,
                },
                circuit.clone(),
            ));
            first += spec.agents_per_trial;
        }
    }
    Ok(out)
}

/// A path as one shell word (single-quoted unless it is plain).
pub fn shell_word(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+:=,@".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The arguments of `cvc train` for a trial, run in its directory: a fresh run, or `--resume`
/// once the run directory holds its `config.toml` (the same rule the Ray driver applies).
pub fn train_args(trial_dir: &Path) -> Vec<String> {
    let mut args: Vec<String> = vec!["train".into()];
    if trial_dir.join(TRIAL_RUN).join("config.toml").exists() {
        args.extend(["--resume".into(), TRIAL_RUN.into()]);
    } else {
        args.extend([
            "--config".into(),
            "config.toml".into(),
            "--out".into(),
            TRIAL_RUN.into(),
        ]);
    }
    args.extend(["--no-progress".into(), "--jobs".into(), "1".into()]);
    args
}

/// Writes the plan of `spec` into `dir` (which may already hold the same plan: planning is
/// idempotent), and returns its trials. `cvc` is the binary `commands.txt` names.
pub fn write_plan(spec: &Spec, dir: &Path, cvc: &Path) -> Result<Vec<Trial>, SweepError> {
    let planned = trials(spec)?;
    let jsonl: String = planned
        .iter()
        .map(|(t, _)| serde_json::to_string(t).map(|s| s + "\n"))
        .collect::<Result<_, _>>()
        .map_err(|e| SweepError::Corrupt {
            path: dir.join("trials.jsonl"),
            msg: e.to_string(),
        })?;
    let list = dir.join("trials.jsonl");
    if list.exists() {
        let old = read_text(&list)?;
        if old != jsonl {
            return Err(SweepError::Busy(format!(
                "{} holds another plan (from a different sweep file, or one since edited); \
                 plan into a new directory",
                dir.display()
            )));
        }
    }
    std::fs::create_dir_all(dir.join("trials")).map_err(io(dir))?;
    let abs = std::fs::canonicalize(dir).map_err(io(dir))?;
    let mut commands = String::new();
    for (t, circuit) in &planned {
        let tdir = t.dir(dir);
        std::fs::create_dir_all(&tdir).map_err(io(&tdir))?;
        let cfg = t.config.to_toml().map_err(|msg| SweepError::Corrupt {
            path: tdir.clone(),
            msg,
        })?;
        write_atomic(&tdir.join("config.toml"), &cfg)?;
        if let Some(src) = circuit {
            write_atomic(&tdir.join(TRIAL_CIRCUIT), src)?;
        }
        commands.push_str(&format!(
            "cd {} && {} train --config config.toml --out {TRIAL_RUN} --no-progress --jobs 1\n",
            shell_word(&t.dir(&abs).display().to_string()),
            shell_word(&cvc.display().to_string()),
        ));
    }
    write_atomic(&dir.join("sweep.toml"), &spec.text)?;
    write_atomic(&dir.join("commands.txt"), &commands)?;
    write_atomic(&list, &jsonl)?;
    Ok(planned.into_iter().map(|(t, _)| t).collect())
}

/// The trials of the plan in `dir` (`trials.jsonl`).
pub fn load_plan(dir: &Path) -> Result<Vec<Trial>, SweepError> {
    let path = dir.join("trials.jsonl");
    if !path.exists() {
        return Err(SweepError::Corrupt {
            path,
            msg: "no plan here (run `cvc sweep plan SWEEP.toml` first)".into(),
        });
    }
    let text = read_text(&path)?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| SweepError::Corrupt {
                path: path.clone(),
                msg: format!("line {}: {e}", i + 1),
            })
        })
        .collect()
}

/// Whether `dir` is a sweep directory (holds a plan).
pub fn is_sweep_dir(dir: &Path) -> bool {
    dir.join("trials.jsonl").is_file()
}
