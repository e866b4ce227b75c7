//! The environment interface the trainer talks to (gymnasium's spaces, spec and step contract),
//! the registry of environment ids, and the checks every environment applies to an action.
//!
//! An environment returns gymnasium's full observation: each component as the f64 value of the
//! f32 gymnasium returns, a `Discrete` observation as its index. Selecting components and
//! one-hot encoding belong to the trainer.

pub mod acrobot;
pub mod bridge;
pub mod cartpole;
pub mod mountain_car;
pub mod mountain_car_continuous;
pub mod pendulum;
pub mod replay;
pub mod time_limit;

pub use acrobot::Acrobot;
pub use cartpole::{CartPole, ObsMode};
pub use mountain_car::MountainCar;
pub use mountain_car_continuous::MountainCarContinuous;
pub use pendulum::Pendulum;
pub use time_limit::TimeLimit;

use std::sync::OnceLock;

/// A gymnasium space of one observation or action.
#[derive(Clone, Debug, PartialEq)]
pub enum Space {
    /// `Discrete(n)`: the integers `0..n`.
    Discrete(usize),
    /// `Box(low, high, shape=(k,))`, `k = low.len() = high.len()`; a bound may be infinite.
    Box { low: Vec<f64>, high: Vec<f64> },
}

impl Space {
    /// How many f64 values one element occupies in a buffer: 1 for `Discrete` (its index), `k`
    /// for a `Box` of shape `(k,)`.
    pub fn value_len(&self) -> usize {
        match self {
            Space::Discrete(_) => 1,
            Space::Box { low, .. } => low.len(),
        }
    }

    /// gymnasium's notation, for messages: `Discrete(2)`, `Box(1,)`.
    pub fn describe(&self) -> String {
        match self {
            Space::Discrete(n) => format!("Discrete({n})"),
            Space::Box { low, .. } => format!("Box({},)", low.len()),
        }
    }
}

/// What the trainer needs to know about an environment before running it.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvSpec {
    /// The gymnasium id (`CartPole-v1`, or `gym:ID` for a bridged one).
    pub id: String,
    pub observation: Space,
    pub action: Space,
    /// The time limit in steps (gymnasium's `TimeLimit`); `None`: episodes end only on
    /// termination.
    pub max_episode_steps: Option<usize>,
    /// The average return at which gymnasium registers the task as solved, where it has one.
    pub reward_threshold: Option<f64>,
}

/// One action, in the form of the environment's action space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action<'a> {
    /// An element of `Discrete(n)`.
    Discrete(usize),
    /// An element of `Box` of shape `(k,)`: `k` values (out-of-bound values are clipped by the
    /// environments that clip, as gymnasium's do).
    Continuous(&'a [f64]),
}

/// Outcome of one environment step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub reward: f64,
    /// The MDP reached a terminal state: no bootstrapping.
    pub terminated: bool,
    /// The episode was cut by the time limit: bootstrap with V(next obs).
    pub truncated: bool,
}

/// Why an environment could not be made or stepped.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("unknown environment `{id}` (known: {}; any other gymnasium id as `gym:ID`)", known.join(", "))]
    UnknownId { id: String, known: Vec<String> },
    #[error("{id}: bad action: {reason}")]
    BadAction { id: String, reason: String },
    #[error("{id}: {reason}")]
    Invalid { id: String, reason: String },
    /// An environment served by another process failed; `stderr_tail` holds the last lines that
    /// process wrote to its standard error.
    #[error("{message}{}", stderr_suffix(stderr_tail))]
    Bridge {
        message: String,
        stderr_tail: String,
    },
}

fn stderr_suffix(tail: &str) -> String {
    if tail.trim().is_empty() {
        String::new()
    } else {
        format!("\nlast lines of its stderr:\n{}", tail.trim_end())
    }
}

/// A seeded, episodic environment with gymnasium's `reset`/`step` contract.
pub trait Env: Send {
    /// Spaces, time limit and reward threshold.
    fn spec(&self) -> &EnvSpec;
    /// Start a new episode, drawing the initial state from the environment's own generator
    /// (gymnasium's `reset(seed)` for the first call, unseeded `reset()` after); writes the first
    /// observation into `obs` (length `spec().observation.value_len()`).
    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError>;
    /// Apply `action`, write the next observation into `obs`.
    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError>;
    /// Generator state between episodes (for checkpoints), as opaque words.
    fn rng_words(&self) -> Vec<u64>;
    /// Restore what `rng_words` returned; `Err` with a reason if the words are malformed.
    fn set_rng_words(&mut self, words: &[u64]) -> Result<(), String>;
}

/// The index of a `Discrete(n)` action, or why `action` is not one.
pub fn discrete_action(spec: &EnvSpec, action: Action<'_>) -> Result<usize, EnvError> {
    let bad = |reason: String| EnvError::BadAction {
        id: spec.id.clone(),
        reason,
    };
    match (&spec.action, action) {
        (Space::Discrete(n), Action::Discrete(a)) if a < *n => Ok(a),
        (Space::Discrete(n), Action::Discrete(a)) => {
            Err(bad(format!("{a} is outside Discrete({n})")))
        }
        (space, Action::Continuous(v)) => Err(bad(format!(
            "got {} numbers for the action space {}",
            v.len(),
            space.describe()
        ))),
        (space, Action::Discrete(a)) => Err(bad(format!(
            "got the discrete action {a} for the action space {}",
            space.describe()
        ))),
    }
}

/// The values of a `Box` action, or why `action` is not one: the length must be the space's
/// and no value may be NaN (infinite values are clipped like any other out-of-bound value).
pub fn continuous_action<'a>(spec: &EnvSpec, action: Action<'a>) -> Result<&'a [f64], EnvError> {
    let bad = |reason: String| EnvError::BadAction {
        id: spec.id.clone(),
        reason,
    };
    match (&spec.action, action) {
        (Space::Box { low, .. }, Action::Continuous(v)) if v.len() == low.len() => {
            match v.iter().position(|x| x.is_nan()) {
                Some(i) => Err(bad(format!("component {i} is NaN"))),
                None => Ok(v),
            }
        }
        (space, Action::Continuous(v)) => Err(bad(format!(
            "got {} numbers for the action space {}",
            v.len(),
            space.describe()
        ))),
        (space, Action::Discrete(a)) => Err(bad(format!(
            "got the discrete action {a} for the action space {}",
            space.describe()
        ))),
    }
}

/// Write an f32 observation into `obs` as f64 values, checking the buffer's length.
pub fn write_obs_f32(spec: &EnvSpec, values: &[f32], obs: &mut [f64]) -> Result<(), EnvError> {
    if obs.len() != values.len() {
        return Err(EnvError::Invalid {
            id: spec.id.clone(),
            reason: format!(
                "observation buffer holds {} values, the observation has {}",
                obs.len(),
                values.len()
            ),
        });
    }
    for (o, &v) in obs.iter_mut().zip(values) {
        *o = f64::from(v);
    }
    Ok(())
}

/// `x ** 2` as numpy evaluates it on a float64 scalar: libm's `pow(x, 2)`, which is not always
/// the correctly rounded `x * x`. The exponent passes through `black_box` so that the compiler
/// cannot turn the call into a multiplication.
pub(crate) fn numpy_square(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

/// `x ** 2` on a float32 scalar: libm's `powf(x, 2)`.
pub(crate) fn numpy_square_f32(x: f32) -> f32 {
    x.powf(std::hint::black_box(2.0))
}

/// Constructor of a registered native environment: seed and time-limit override.
type Maker = fn(u64, Option<usize>) -> Result<Box<dyn Env>, EnvError>;

/// Wraps a native environment in its time limit.
fn limited<E: Env + 'static>(env: E, limit: Option<usize>) -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(TimeLimit::new(env, limit)?))
}

/// Every native environment: gymnasium id -> constructor (the spec comes with the environment).
const REGISTRY: &[(&str, Maker)] = &[
    ("CartPole-v1", |s, l| limited(CartPole::v1(s), l)),
    ("CartPole-v0", |s, l| limited(CartPole::v0(s), l)),
    ("Acrobot-v1", |s, l| limited(Acrobot::v1(s), l)),
    ("MountainCar-v0", |s, l| limited(MountainCar::v0(s), l)),
    ("MountainCarContinuous-v0", |s, l| {
        limited(MountainCarContinuous::v0(s), l)
    }),
    ("Pendulum-v1", |s, l| limited(Pendulum::v1(s), l)),
];

/// The ids `make` builds natively, in registry order.
pub fn native_ids() -> &'static [&'static str] {
    static IDS: OnceLock<Vec<&'static str>> = OnceLock::new();
    IDS.get_or_init(|| REGISTRY.iter().map(|(id, _)| *id).collect())
}

/// The environment named `id`, its resets reproducing gymnasium's `reset(seed=seed)` followed
/// by unseeded resets. `max_episode_steps` overrides the registered time limit (gymnasium's
/// `make(id, max_episode_steps=...)`).
pub fn make(
    id: &str,
    seed: u64,
    max_episode_steps: Option<usize>,
) -> Result<Box<dyn Env>, EnvError> {
    make_with_python(id, seed, max_episode_steps, None)
}

/// `make`, naming the Python interpreter that serves `gym:` ids (`None`: `CVC_PYTHON`, else
/// `python3`); native ids ignore it.
pub fn make_with_python(
    id: &str,
    seed: u64,
    max_episode_steps: Option<usize>,
    python: Option<&std::path::Path>,
) -> Result<Box<dyn Env>, EnvError> {
    if let Some(gym_id) = id.strip_prefix("gym:") {
        let opts = bridge::BridgeOptions {
            python: python.map(std::path::Path::to_path_buf),
            max_episode_steps,
            ..bridge::BridgeOptions::default()
        };
        return Ok(Box::new(bridge::GymBridge::start(gym_id, seed, &opts)?));
    }
    match REGISTRY.iter().find(|(name, _)| *name == id) {
        Some((_, maker)) => maker(seed, max_episode_steps),
        None => Err(EnvError::UnknownId {
            id: id.to_string(),
            known: native_ids().iter().map(|s| s.to_string()).collect(),
        }),
    }
}
