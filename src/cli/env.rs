//! `cvc env`: replays actions on a freshly seeded environment and prints one JSON line for the
//! reset and one per step.

use anyhow::Context;
use cvc::rl::env::replay::{replay, ActionText};
use std::path::PathBuf;

/// Arguments of `cvc env`.
#[derive(clap::Args)]
pub struct EnvArgs {
    /// A gymnasium id (`CartPole-v1`, `Pendulum-v1`, ...), or gym:ID for any gymnasium
    /// environment through the bridge.
    pub id: String,
    /// The Python interpreter (with gymnasium) that serves gym:ID (default: $CVC_PYTHON, else
    /// python3).
    #[arg(long, value_name = "PATH")]
    pub python: Option<PathBuf>,
    /// Seed of the reset (gymnasium's `reset(seed=S)`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Actions separated by commas: integers for a Discrete space, numbers for a Box space (a
    /// multi-dimensional action's numbers separated by spaces).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "actions_file")]
    pub actions: Option<String>,
    /// A file with one action per line (`#` comments and blank lines are skipped).
    #[arg(long, value_name = "FILE")]
    pub actions_file: Option<PathBuf>,
}

/// `cvc env`: `{"obs":[...]}` for the reset, then
/// `{"obs":[...],"reward":r,"terminated":b,"truncated":b}` per step.
pub fn env_command(a: &EnvArgs) -> anyhow::Result<()> {
    let file_text = match &a.actions_file {
        Some(p) => {
            Some(std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
        }
        None => None,
    };
    let name = a
        .actions_file
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    let actions = match &file_text {
        Some(text) => ActionText::File { name: &name, text },
        None => ActionText::List(a.actions.as_deref().unwrap_or("")),
    };
    let lines = replay(&a.id, a.seed, actions, a.python.as_deref())?;
    let mut out = String::new();
    for l in &lines {
        out.push_str(&l.to_json());
        out.push('\n');
    }
    print!("{out}");
    Ok(())
}
