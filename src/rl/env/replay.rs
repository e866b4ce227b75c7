//! Replaying a list of actions on a freshly seeded environment (`cvc env`): parsing the action
//! list or file against the action space, stepping, and the JSON line of each reset and step.

use super::{make_with_python, Action, EnvError, Space, Step};

/// One action as parsed from text, in the form of the action space.
#[derive(Clone, Debug, PartialEq)]
pub enum OwnedAction {
    Discrete(usize),
    Continuous(Vec<f64>),
}

impl OwnedAction {
    pub fn as_action(&self) -> Action<'_> {
        match self {
            OwnedAction::Discrete(a) => Action::Discrete(*a),
            OwnedAction::Continuous(v) => Action::Continuous(v),
        }
    }
}

/// Why replaying could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A malformed action: where it is (`--actions` action 3, or `FILE:7`) and what is wrong.
    #[error("{location} (`{text}`): {reason}")]
    BadAction {
        location: String,
        text: String,
        reason: String,
    },
    #[error(transparent)]
    Env(#[from] EnvError),
}

/// Parse one action's text for `space`: a non-negative integer below `n` for `Discrete(n)`; `k`
/// finite numbers separated by whitespace for a `Box` of shape `(k,)`.
fn parse_action(text: &str, space: &Space, location: String) -> Result<OwnedAction, ReplayError> {
    let bad = |reason: String| ReplayError::BadAction {
        location: location.clone(),
        text: text.to_string(),
        reason,
    };
    match space {
        Space::Discrete(n) => {
            let a: usize = text
                .parse()
                .map_err(|_| bad("not a non-negative integer".into()))?;
            if a >= *n {
                return Err(bad(format!("outside the action space Discrete({n})")));
            }
            Ok(OwnedAction::Discrete(a))
        }
        Space::Box { low, .. } => {
            let values = text
                .split_whitespace()
                .map(|w| {
                    let v: f64 = w
                        .parse()
                        .map_err(|_| bad(format!("`{w}` is not a number")))?;
                    if v.is_finite() {
                        Ok(v)
                    } else {
                        Err(bad(format!("`{w}` is not a finite number")))
                    }
                })
                .collect::<Result<Vec<f64>, _>>()?;
            if values.len() != low.len() {
                return Err(bad(format!(
                    "{} numbers for the action space {}",
                    values.len(),
                    space.describe()
                )));
            }
            Ok(OwnedAction::Continuous(values))
        }
    }
}

/// Parse `--actions A0,A1,...`: actions separated by commas (the numbers of a multi-dimensional
/// `Box` action separated by spaces). An empty list means no actions.
pub fn parse_action_list(list: &str, space: &Space) -> Result<Vec<OwnedAction>, ReplayError> {
    if list.trim().is_empty() {
        return Ok(Vec::new());
    }
    let count = list.split(',').count();
    list.split(',')
        .enumerate()
        .map(|(i, item)| {
            let location = format!("--actions: action {} of {count}", i + 1);
            parse_action(item.trim(), space, location)
        })
        .collect()
}

/// Parse an actions file: one action per line (a `Box` action's numbers separated by spaces
/// or commas); blank lines and lines starting with `#` are skipped. `name` is the file's name
/// for messages.
pub fn parse_action_file(
    text: &str,
    name: &str,
    space: &Space,
) -> Result<Vec<OwnedAction>, ReplayError> {
    text.lines()
        .enumerate()
        .filter(|(_, line)| {
            let l = line.trim();
            !l.is_empty() && !l.starts_with('#')
        })
        .map(|(i, line)| {
            let item = line.trim().replace(',', " ");
            parse_action(item.trim(), space, format!("{name}:{}", i + 1))
        })
        .collect()
}

/// One printed line: the observation after the reset (`step: None`) or after a step.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayLine {
    pub obs: Vec<f64>,
    pub step: Option<Step>,
}

impl ReplayLine {
    /// `{"obs":[...]}` for the reset, `{"obs":[...],"reward":r,"terminated":b,"truncated":b}`
    /// for a step; numbers in their shortest round-trip form (a non-finite reward as `null`).
    pub fn to_json(&self) -> String {
        let obs = serde_json::to_string(&self.obs).unwrap_or_else(|_| "[]".into());
        match self.step {
            None => format!("{{\"obs\":{obs}}}"),
            Some(s) => format!(
                "{{\"obs\":{obs},\"reward\":{},\"terminated\":{},\"truncated\":{}}}",
                serde_json::to_string(&s.reward).unwrap_or_else(|_| "null".into()),
                s.terminated,
                s.truncated
            ),
        }
    }
}

/// Where `cvc env` reads its actions from.
#[derive(Clone, Copy, Debug)]
pub enum ActionText<'a> {
    /// `--actions A0,A1,...`.
    List(&'a str),
    /// An actions file's name (for messages) and contents.
    File { name: &'a str, text: &'a str },
}

/// `reset(seed)` on a fresh `id`, then every action in order (stepping on past the end of an
/// episode, as gymnasium does): the reset's line and one line per step. The actions are parsed
/// against the environment's action space before the first step. `python` names the
/// interpreter of a `gym:` id (`None`: `CVC_PYTHON`, else `python3`).
pub fn replay(
    id: &str,
    seed: u64,
    actions: ActionText<'_>,
    python: Option<&std::path::Path>,
) -> Result<Vec<ReplayLine>, ReplayError> {
    let mut env = make_with_python(id, seed, None, python)?;
    let space = env.spec().action.clone();
    let actions = match actions {
        ActionText::List(list) => parse_action_list(list, &space)?,
        ActionText::File { name, text } => parse_action_file(text, name, &space)?,
    };
    let mut obs = vec![0.0; env.spec().observation.value_len()];
    env.reset(&mut obs)?;
    let mut lines = Vec::with_capacity(actions.len() + 1);
    lines.push(ReplayLine {
        obs: obs.clone(),
        step: None,
    });
    for a in &actions {
        let step = env.step(a.as_action(), &mut obs)?;
        lines.push(ReplayLine {
            obs: obs.clone(),
            step: Some(step),
        });
    }
    Ok(lines)
}
