//! The sweep file (`SWEEP.toml`): a base config (any `cvc train` key), the axes (a grid over one
//! key's values, or a list of points that set several keys together), and the agents per cell
//! (`seeds`); expanded here into the cells of the grid, each a resolved `Config`.

use super::SweepError;
use crate::rl::config::Config;
use std::path::{Path, PathBuf};

/// Keys the sweep sets itself in every trial, so neither the base nor an axis may.
const SWEEP_OWNED: [&str; 2] = ["agents", "first_agent"];

/// One value of an axis: the keys it sets and how the table names it.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// The point's name in the cell's label and the table's axis column.
    pub text: String,
    pub keys: toml::Table,
}

/// One axis of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub points: Vec<Point>,
}

/// A parsed sweep file.
#[derive(Clone, Debug)]
pub struct Spec {
    /// The file it came from (errors name it).
    pub path: PathBuf,
    /// Its text, kept with the plan.
    pub text: String,
    /// `name`, else the file's stem (the default sweep directory is `sweeps/<name>`).
    pub name: String,
    /// Agents per cell: agent k of a cell is seeded `agent_seed(seed, k)`, as agent k of
    /// `cvc train --agents seeds`.
    pub seeds: usize,
    /// Agents per trial (1: one trial per agent, the finest schedule).
    pub agents_per_trial: usize,
    pub base: toml::Table,
    pub axes: Vec<Axis>,
}

/// One point of the grid: its label, its coordinate on each axis, and its resolved config
/// (with `agents` and `first_agent` still to be set per trial).
#[derive(Clone, Debug)]
pub struct Cell {
    pub label: String,
    /// (axis name, the point's text) per axis, in the file's order.
    pub coords: Vec<(String, String)>,
    pub config: Config,
}

fn err(path: &Path, msg: impl Into<String>) -> SweepError {
    SweepError::Spec {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

/// A TOML value as the table shows it: strings without quotes, everything else as TOML.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn check_keys(path: &Path, where_: &str, t: &toml::Table) -> Result<(), SweepError> {
    for k in SWEEP_OWNED {
        if t.contains_key(k) {
            return Err(err(
                path,
                format!(
                    "{where_}: `{k}` is set by the sweep (each cell has `seeds` agents, split \
                     into trials of `agents_per_trial`); remove it"
                ),
            ));
        }
    }
    Ok(())
}

fn count(
    path: &Path,
    doc: &toml::Table,
    key: &str,
    default: Option<usize>,
) -> Result<usize, SweepError> {
    match doc.get(key) {
        None => default.ok_or_else(|| err(path, format!("`{key} = N` is required"))),
        Some(toml::Value::Integer(n)) if *n >= 1 && *n <= 1_000_000 => Ok(*n as usize),
        Some(v) => Err(err(
            path,
            format!("`{key}` must be an integer from 1 to 1000000, got {v}"),
        )),
    }
}

fn parse_axis(path: &Path, i: usize, v: &toml::Value) -> Result<Axis, SweepError> {
    let where_ = format!("axis {}", i + 1);
    let t = v
        .as_table()
        .ok_or_else(|| err(path, format!("{where_}: expected a table ([[axis]])")))?;
    for k in t.keys() {
        if !["name", "key", "values", "points"].contains(&k.as_str()) {
            return Err(err(
                path,
                format!("{where_}: unknown field `{k}` (expected name, key + values, or points)"),
            ));
        }
    }
    let name = match t.get("name") {
        Some(toml::Value::String(s)) => Some(s.clone()),
        Some(_) => return Err(err(path, format!("{where_}: `name` must be a string"))),
        None => None,
    };
    let points = match (t.get("key"), t.get("values"), t.get("points")) {
        (Some(toml::Value::String(key)), Some(toml::Value::Array(values)), None) => {
            if values.is_empty() {
                return Err(err(path, format!("{where_}: `values` is empty")));
            }
            let pts: Vec<Point> = values
                .iter()
                .map(|v| {
                    let mut keys = toml::Table::new();
                    keys.insert(key.clone(), v.clone());
                    Point {
                        text: value_text(v),
                        keys,
                    }
                })
                .collect();
            let axis = Axis {
                name: name.unwrap_or_else(|| key.clone()),
                points: pts,
            };
            return finish_axis(path, &where_, axis);
        }
        (None, None, Some(toml::Value::Array(points))) => points,
        _ => {
            return Err(err(
                path,
                format!(
                    "{where_}: give either `key = \"NAME\"` with `values = [...]`, or \
                     `points = [{{...}}, ...]`"
                ),
            ))
        }
    };
    if points.is_empty() {
        return Err(err(path, format!("{where_}: `points` is empty")));
    }
    let mut pts = Vec::with_capacity(points.len());
    for (j, p) in points.iter().enumerate() {
        let keys = p
            .as_table()
            .ok_or_else(|| err(path, format!("{where_}, point {}: expected a table", j + 1)))?
            .clone();
        let text = match keys.get("label") {
            Some(toml::Value::String(s)) => s.clone(),
            _ => keys
                .iter()
                .map(|(k, v)| format!("{k}={}", value_text(v)))
                .collect::<Vec<_>>()
                .join(" "),
        };
        pts.push(Point { text, keys });
    }
    let axis = Axis {
        name: name.unwrap_or_else(|| format!("axis{}", i + 1)),
        points: pts,
    };
    finish_axis(path, &where_, axis)
}

fn finish_axis(path: &Path, where_: &str, axis: Axis) -> Result<Axis, SweepError> {
    for p in &axis.points {
        check_keys(path, where_, &p.keys)?;
    }
    Ok(axis)
}

impl Spec {
    /// Reads and checks a sweep file.
    pub fn from_file(path: &Path) -> Result<Spec, SweepError> {
        let text = super::read_text(path)?;
        Spec::from_str(path, &text)
    }

    /// Parses the text of the sweep file at `path`.
    pub fn from_str(path: &Path, text: &str) -> Result<Spec, SweepError> {
        let doc: toml::Table = toml::from_str(text).map_err(|e| err(path, e.to_string()))?;
        for k in doc.keys() {
            if !["name", "seeds", "agents_per_trial", "base", "axis"].contains(&k.as_str()) {
                return Err(err(
                    path,
                    format!(
                        "unknown top-level key `{k}` (expected name, seeds, agents_per_trial, \
                         [base], [[axis]]; training keys go under [base])"
                    ),
                ));
            }
        }
        let name = match doc.get("name") {
            Some(toml::Value::String(s)) if !s.trim().is_empty() => s.clone(),
            Some(_) => return Err(err(path, "`name` must be a non-empty string")),
            None => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into()),
        };
        let seeds = count(path, &doc, "seeds", None)?;
        let agents_per_trial = count(path, &doc, "agents_per_trial", Some(1))?;
        let base = match doc.get("base") {
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => return Err(err(path, "`base` must be a table ([base])")),
            None => toml::Table::new(),
        };
        check_keys(path, "[base]", &base)?;
        let axes = match doc.get("axis") {
            Some(toml::Value::Array(a)) => a
                .iter()
                .enumerate()
                .map(|(i, v)| parse_axis(path, i, v))
                .collect::<Result<Vec<_>, _>>()?,
            Some(_) => return Err(err(path, "`axis` must be an array of tables ([[axis]])")),
            None => Vec::new(),
        };
        let spec = Spec {
            path: path.to_path_buf(),
            text: text.to_string(),
            name,
            seeds,
            agents_per_trial,
            base,
            axes,
        };
        // Resolve every cell once here, so a bad key or value is reported before anything
        // is written.
        spec.cells()?;
        Ok(spec)
    }

    /// The directory relative paths in the file (circuits) are read from.
    pub fn root(&self) -> PathBuf {
        match self.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    /// The cells of the grid: the product of the axes, the first axis outermost. A cell's
    /// keys are the base's, overridden by its points' in axis order; its label is its points'
    /// texts joined by `, ` (the base's label, or the environment's default, without axes).
    pub fn cells(&self) -> Result<Vec<Cell>, SweepError> {
        let n: usize = self.axes.iter().map(|a| a.points.len()).product();
        if n.saturating_mul(self.seeds) > 1_000_000 {
            return Err(err(
                &self.path,
                format!("{n} cells x {} seeds is more than 10^6 agents", self.seeds),
            ));
        }
        let mut cells = Vec::with_capacity(n);
        let mut labels = std::collections::HashMap::new();
        for index in 0..n {
            // Mixed-radix digits of `index`, the last axis fastest.
            let mut rest = index;
            let mut picks = vec![0; self.axes.len()];
            for (a, axis) in self.axes.iter().enumerate().rev() {
                picks[a] = rest % axis.points.len();
                rest /= axis.points.len();
            }
            let mut table = self.base.clone();
            let mut coords = Vec::with_capacity(self.axes.len());
            for (axis, &p) in self.axes.iter().zip(&picks) {
                let point = &axis.points[p];
                for (k, v) in &point.keys {
                    table.insert(k.clone(), v.clone());
                }
                coords.push((axis.name.clone(), point.text.clone()));
            }
            let label = if coords.is_empty() {
                None
            } else {
                Some(
                    coords
                        .iter()
                        .map(|(_, t)| t.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                )
            };
            let has_label = table.contains_key("label");
            let mut config: Config = toml::Value::Table(table).try_into().map_err(|e| {
                err(
                    &self.path,
                    format!("cell {}: {}", label.as_deref().unwrap_or("[base]"), e),
                )
            })?;
            config.normalize();
            config.label = match label {
                Some(l) => l,
                None if has_label => config.label,
                None => crate::rl::config::default_label(&config.env),
            };
            config.agents = self.agents_per_trial.min(self.seeds);
            config
                .validate()
                .map_err(|e| err(&self.path, format!("cell {}: {e}", config.label)))?;
            if let Some(j) = labels.insert(config.label.clone(), index) {
                return Err(err(
                    &self.path,
                    format!(
                        "cells {} and {} are both named `{}`; give the points distinct labels",
                        j + 1,
                        index + 1,
                        config.label
                    ),
                ));
            }
            cells.push(Cell {
                label: config.label.clone(),
                coords,
                config,
            });
        }
        Ok(cells)
    }
}
