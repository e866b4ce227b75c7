//! The gymnasium bridge: `gym:ID` environments served by the real gymnasium in a Python child
//! process, one child per environment instance, over a small versioned protocol on its pipes.
//!
//! # Starting
//! The interpreter is the explicit one (`--python`), else `CVC_PYTHON`, else `python3`. The child
//! runs `python -c <gym_bridge.py> <request>` (the script ships inside the binary), where the
//! request is a JSON object `{"protocol": 1, "id": ID, "max_episode_steps": N | null}`. The
//! child puts itself on a private copy of its stdout (fd 1 is pointed at stderr, so whatever an
//! environment prints cannot corrupt the protocol), imports gymnasium, calls
//! `gymnasium.make(ID, max_episode_steps=N)` and answers with a hello frame, or an error frame
//! whose `kind` says what went wrong: `no_gymnasium` (the import failed), `make` (gymnasium's
//! own message for an unknown id or a missing extra), `protocol`.
//!
//! # Protocol 1
//! Every frame from the child is `tag: u8, len: u32 LE, payload[len]`:
//! - `J`: JSON. The hello: `{"protocol": 1, "id", "gymnasium", "numpy", "python", "executable",
//!   "observation": SPACE, "action": SPACE, "max_episode_steps": N | null,
//!   "reward_threshold": X | null}` with SPACE one of `{"type": "discrete", "n", "start"}`,
//!   `{"type": "box", "shape", "dtype", "low": [...], "high": [...]}` (non-finite bounds as the
//!   strings `"inf"`, `"-inf"`, `"nan"`), `{"type": "other", "class", "repr"}`; and `{"ok": true}`.
//! - `O`: the observation after a reset, `obs_len` f64 LE.
//! - `T`: a transition, `obs_len` f64, reward f64, flags u8 (1 terminated, 2 truncated, 4 the
//!   generator words follow, 8 the generator cannot be saved), then with flag 4: `count: u32`
//!   and `count` u64 words.
//! - `E`: JSON `{"kind", "type", "message", "traceback"}` for an exception in the child.
//!
//! Requests are an opcode byte and a fixed payload: `R` reset (`u8` 1 = seeded, `u64` seed)
//! -> `O`; `S` step (an `i64` index for `Discrete`, `action_len` f64 for `Box`) -> `T`; `P` set
//! the generator (`count: u32`, `count` u64 words) -> `J`; `Q` (or end of input) quit.
//!
//! Numbers cross as raw little-endian f64, so a float32 observation arrives as the exact f64 of
//! its f32 and a float32 action is the f64 rounded once, by numpy, as gymnasium would. Binary
//! step frames rather than JSON lines: a JSON step costs the child a `json.dumps` of the
//! observation and the parent a float parse per component for no gain in exactness (measured in
//! `docs/environments.md`, section "The gymnasium bridge").
//!
//! # Seeds and checkpoints
//! The first reset is `reset(seed=seed)`, every later one unseeded, so a bridged run draws the
//! same initial states as gymnasium (and as the native ports). The child appends its
//! `np_random` state (PCG64 state and increment, numpy's buffered 32-bit half) to the transition
//! that ends an episode; `rng_words` returns the latest one with the episode count, and
//! `set_rng_words` sends it back, so a run resumed between episodes continues identically.
//!
//! # Failures
//! Every failure is an `EnvError::Bridge` naming the id; a child that dies or hangs is detected
//! (reads wait on the pipe and on the child's exit, never forever), reported with the episode
//! and step and the tail of its stderr, and the child is killed and reaped on drop.

mod child;

use self::child::{Child, ChildError};
use super::{continuous_action, discrete_action, Action, Env, EnvError, EnvSpec, Space, Step};
use serde::Deserialize;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The child's program, shipped inside the binary.
pub const SCRIPT: &str = include_str!("gym_bridge.py");
/// Protocol version spoken by `SCRIPT` and checked in the hello.
pub const PROTOCOL: u32 = 1;
/// The gymnasium release the bridge is tested against (and the one the pip hint names).
pub const GYMNASIUM_VERSION: &str = "1.4.0";
/// The interpreter used when neither an explicit one nor `CVC_PYTHON` is given.
pub const DEFAULT_PYTHON: &str = "python3";
/// How long one answer from the child may take by default (importing gymnasium included).
pub const DEFAULT_REPLY_TIMEOUT: Duration = Duration::from_secs(300);

/// First of `rng_words`: "cvcgym" and format 1.
const WORDS_TAG: u64 = 0x6376_6367_796d_0001;
const WORDS_SEEDED: u64 = 1;
const WORDS_CHILD: u64 = 2;
/// Generator words the child may send (PCG64 needs 7).
const MAX_CHILD_WORDS: usize = 4096;

const FLAG_TERMINATED: u8 = 1;
const FLAG_TRUNCATED: u8 = 2;
const FLAG_WORDS: u8 = 4;
const FLAG_NO_WORDS: u8 = 8;

/// How to start a bridged environment.
#[derive(Clone, Debug)]
pub struct BridgeOptions {
    /// The interpreter; `None`: `CVC_PYTHON`, else `python3`.
    pub python: Option<PathBuf>,
    /// gymnasium's `make(id, max_episode_steps=...)`; `None`: the registered limit.
    pub max_episode_steps: Option<usize>,
    /// The longest wait for the child's hello (importing gymnasium and making the env).
    pub startup_timeout: Duration,
    /// The longest wait for any later answer of the child.
    pub reply_timeout: Duration,
}

impl Default for BridgeOptions {
    fn default() -> Self {
        BridgeOptions {
            python: None,
            max_episode_steps: None,
            startup_timeout: DEFAULT_REPLY_TIMEOUT,
            reply_timeout: DEFAULT_REPLY_TIMEOUT,
        }
    }
}

/// The interpreter to run and where that choice came from (for messages).
pub fn resolve_python(explicit: Option<&Path>) -> (PathBuf, &'static str) {
    if let Some(p) = explicit {
        return (p.to_path_buf(), "given with --python");
    }
    match std::env::var_os("CVC_PYTHON") {
        Some(p) if !p.is_empty() => (PathBuf::from(p), "from CVC_PYTHON"),
        _ => (PathBuf::from(DEFAULT_PYTHON), "the default"),
    }
}

/// A number in the hello: JSON has no infinities, so they arrive as strings.
#[derive(Deserialize)]
#[serde(untagged)]
enum Number {
    Value(f64),
    Named(String),
}

impl Number {
    fn value(&self) -> Result<f64, String> {
        match self {
            Number::Value(v) => Ok(*v),
            Number::Named(s) => match s.as_str() {
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                "nan" => Ok(f64::NAN),
                other => Err(format!("`{other}` is not a number")),
            },
        }
    }
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
enum SpaceDesc {
    Discrete {
        n: i64,
        start: i64,
    },
    Box {
        shape: Vec<usize>,
        dtype: String,
        low: Vec<Number>,
        high: Vec<Number>,
    },
    Other {
        class: String,
        repr: String,
    },
}

#[derive(Deserialize)]
struct Hello {
    protocol: u32,
    gymnasium: String,
    observation: SpaceDesc,
    action: SpaceDesc,
    max_episode_steps: Option<usize>,
    reward_threshold: Option<Number>,
}

#[derive(Deserialize)]
struct ChildFailure {
    kind: String,
    #[serde(rename = "type")]
    type_name: String,
    message: String,
    traceback: String,
}

/// A gymnasium space as the trainer sees it, or why the trainer cannot feed it.
fn to_space(desc: &SpaceDesc, role: &str) -> Result<Space, String> {
    let refuse = |what: &str, why: &str| {
        Err(format!(
            "its {role} space {what} {why}; the trainer feeds Discrete(n) and one-dimensional \
             Box spaces"
        ))
    };
    match desc {
        SpaceDesc::Discrete { n, .. } if *n >= 1 => Ok(Space::Discrete(*n as usize)),
        SpaceDesc::Discrete { n, start } => {
            refuse(&format!("Discrete({n}, start={start})"), "is empty")
        }
        SpaceDesc::Box {
            shape,
            dtype,
            low,
            high,
        } => {
            let what = format!("Box(shape={shape:?}, {dtype})");
            if shape.len() > 1 {
                return refuse(&what, &format!("has {} dimensions", shape.len()));
            }
            let parse = |v: &[Number]| v.iter().map(Number::value).collect::<Result<Vec<_>, _>>();
            let (low, high) = (parse(low)?, parse(high)?);
            let len = shape.iter().product::<usize>();
            if low.len() != len || high.len() != len || len == 0 {
                return refuse(&what, "has bounds that do not match its shape");
            }
            Ok(Space::Box { low, high })
        }
        SpaceDesc::Other { class, repr } => refuse(repr, &format!("is a {class}")),
    }
}

/// One gymnasium environment in a Python child process.
pub struct GymBridge {
    child: Child,
    spec: EnvSpec,
    /// The gymnasium version the child imported.
    gymnasium: String,
    seed: u64,
    /// The first reset (the seeded one) has happened, or a restored generator replaces it.
    seeded: bool,
    /// Resets so far (episode numbers in messages; carried through checkpoints).
    episodes: u64,
    /// Steps of the current episode.
    steps: u64,
    /// The child's generator at the last episode end (or as restored); empty if unknown.
    child_words: Vec<u64>,
    obs_len: usize,
    request: Vec<u8>,
}

impl GymBridge {
    /// Start the child for gymnasium id `gym_id` (without the `gym:` prefix) and read its spec.
    pub fn start(gym_id: &str, seed: u64, opts: &BridgeOptions) -> Result<GymBridge, EnvError> {
        let id = format!("gym:{gym_id}");
        let (python, origin) = resolve_python(opts.python.as_deref());
        let request = serde_json::json!({
            "protocol": PROTOCOL,
            "id": gym_id,
            "max_episode_steps": opts.max_episode_steps,
        })
        .to_string();
        let args = [OsString::from(request)];
        let mut child =
            Child::spawn(&python, SCRIPT, &args, opts.startup_timeout).map_err(|e| match e {
                ChildError::Spawn { source, .. } => bridge_error(format!(
                    "{id}: cannot start the Python interpreter `{}` ({origin}): {source}; point \
                     --python or CVC_PYTHON at a Python 3 with gymnasium \
                     (pip install \"gymnasium=={GYMNASIUM_VERSION}\")",
                    python.display()
                )),
                other => from_child(&id, "while starting", other),
            })?;
        let tag = child
            .recv()
            .map_err(|e| from_child(&id, "before its first answer", e))?;
        let hello: Hello = match tag {
            b'J' => serde_json::from_slice(child.payload())
                .map_err(|e| bridge_error(format!("{id}: malformed hello from the child: {e}")))?,
            b'E' => return Err(startup_failure(&id, &python, child.payload())),
            t => return Err(unexpected(&id, t, "the hello")),
        };
        child.set_reply_timeout(opts.reply_timeout);
        if hello.protocol != PROTOCOL {
            return Err(bridge_error(format!(
                "{id}: the child speaks protocol {}, this cvc speaks {PROTOCOL}",
                hello.protocol
            )));
        }
        let invalid = |reason: String| EnvError::Invalid {
            id: id.clone(),
            reason,
        };
        let observation = to_space(&hello.observation, "observation").map_err(invalid)?;
        let action = to_space(&hello.action, "action").map_err(invalid)?;
        let reward_threshold = match &hello.reward_threshold {
            Some(n) => Some(n.value().map_err(invalid)?),
            None => None,
        };
        let obs_len = observation.value_len();
        Ok(GymBridge {
            child,
            spec: EnvSpec {
                id,
                observation,
                action,
                max_episode_steps: hello.max_episode_steps,
                reward_threshold,
            },
            gymnasium: hello.gymnasium,
            seed,
            seeded: false,
            episodes: 0,
            steps: 0,
            child_words: Vec::new(),
            obs_len,
            request: Vec::with_capacity(64),
        })
    }

    /// The gymnasium version the child runs.
    pub fn gymnasium_version(&self) -> &str {
        &self.gymnasium
    }

    /// The child's process id.
    pub fn child_pid(&self) -> u32 {
        self.child.pid()
    }

    /// Send the prepared request and read the answer; an `E` frame becomes the error.
    fn exchange(&mut self, doing: &'static str) -> Result<u8, EnvError> {
        let (id, episodes, steps) = (&self.spec.id, self.episodes, self.steps);
        // Formatted only on failure: the step path stays allocation-free.
        let position =
            || format!("while {doing} (episode {episodes} of this environment, step {steps})");
        if let Err(e) = self.child.send(&self.request) {
            return Err(from_child(id, &position(), e));
        }
        match self.child.recv() {
            Ok(b'E') => Err(remote_failure(id, &position(), self.child.payload())),
            Ok(tag) => Ok(tag),
            Err(e) => Err(from_child(id, &position(), e)),
        }
    }

    fn check_obs_buffer(&self, obs: &[f64]) -> Result<(), EnvError> {
        if obs.len() == self.obs_len {
            return Ok(());
        }
        Err(EnvError::Invalid {
            id: self.spec.id.clone(),
            reason: format!(
                "observation buffer holds {} values, the observation has {}",
                obs.len(),
                self.obs_len
            ),
        })
    }
}

impl Env for GymBridge {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError> {
        self.check_obs_buffer(obs)?;
        self.request.clear();
        self.request.push(b'R');
        self.request.push(u8::from(!self.seeded));
        self.request.extend_from_slice(&self.seed.to_le_bytes());
        self.episodes += 1;
        self.steps = 0;
        let tag = self.exchange("resetting")?;
        let payload = self.child.payload();
        if tag != b'O' || payload.len() != 8 * obs.len() {
            return Err(unexpected(&self.spec.id, tag, "a reset"));
        }
        decode_f64s(payload, obs);
        self.seeded = true;
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError> {
        self.check_obs_buffer(obs)?;
        self.request.clear();
        self.request.push(b'S');
        match self.spec.action {
            Space::Discrete(_) => {
                let a = discrete_action(&self.spec, action)?;
                self.request.extend_from_slice(&(a as i64).to_le_bytes());
            }
            Space::Box { .. } => {
                for v in continuous_action(&self.spec, action)? {
                    self.request.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        self.steps += 1;
        let n = 8 * obs.len();
        let tag = self.exchange("stepping")?;
        let payload = self.child.payload();
        if tag != b'T' || payload.len() < n + 9 {
            return Err(unexpected(&self.spec.id, tag, "a step"));
        }
        decode_f64s(&payload[..n], obs);
        let reward = read_f64(&payload[n..n + 8]);
        let flags = payload[n + 8];
        if flags & FLAG_WORDS != 0 {
            // Reuses the vector: no allocation once the first episode has ended.
            if !decode_words(&payload[n + 9..], &mut self.child_words) {
                return Err(unexpected(&self.spec.id, tag, "generator words"));
            }
        } else if flags & FLAG_NO_WORDS != 0 {
            self.child_words.clear();
        }
        Ok(Step {
            reward,
            terminated: flags & FLAG_TERMINATED != 0,
            truncated: flags & FLAG_TRUNCATED != 0,
        })
    }

    /// `[tag, flags, episodes, seed, child words...]`: flags say whether the seeded reset
    /// happened and whether the child's generator words follow.
    fn rng_words(&self) -> Vec<u64> {
        let has_child = self.seeded && !self.child_words.is_empty();
        let flags = u64::from(self.seeded) * WORDS_SEEDED + u64::from(has_child) * WORDS_CHILD;
        let mut w = vec![WORDS_TAG, flags, self.episodes, self.seed];
        if has_child {
            w.extend_from_slice(&self.child_words);
        }
        w
    }

    fn set_rng_words(&mut self, words: &[u64]) -> Result<(), String> {
        let id = &self.spec.id;
        let [tag, flags, episodes, seed, child @ ..] = words else {
            return Err(format!(
                "{id}: {} generator words, need at least 4",
                words.len()
            ));
        };
        if *tag != WORDS_TAG {
            return Err(format!(
                "{id}: the generator words are not a gymnasium bridge's"
            ));
        }
        let seeded = flags & WORDS_SEEDED != 0;
        if seeded && flags & WORDS_CHILD == 0 {
            return Err(format!(
                "{id}: the checkpoint holds no generator state for the child (its np_random \
                 could not be saved), so the run cannot resume identically"
            ));
        }
        if child.len() > MAX_CHILD_WORDS {
            return Err(format!("{id}: {} child generator words", child.len()));
        }
        if seeded {
            self.request.clear();
            self.request.push(b'P');
            self.request
                .extend_from_slice(&(child.len() as u32).to_le_bytes());
            for w in child {
                self.request.extend_from_slice(&w.to_le_bytes());
            }
            let tag = self
                .exchange("restoring the generator")
                .map_err(|e| e.to_string())?;
            if tag != b'J' {
                let id = &self.spec.id;
                return Err(unexpected(id, tag, "restoring the generator").to_string());
            }
        }
        self.seeded = seeded;
        self.seed = *seed;
        self.episodes = *episodes;
        self.steps = 0;
        self.child_words = child.to_vec();
        Ok(())
    }
}

fn decode_f64s(bytes: &[u8], out: &mut [f64]) {
    for (o, c) in out.iter_mut().zip(bytes.chunks_exact(8)) {
        *o = read_f64(c);
    }
}

fn read_f64(c: &[u8]) -> f64 {
    f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])
}

/// `count: u32, count u64` exactly filling `bytes`, into `out`; `false` if malformed.
fn decode_words(bytes: &[u8], out: &mut Vec<u64>) -> bool {
    let Some((count, rest)) = bytes.split_first_chunk::<4>() else {
        return false;
    };
    let count = u32::from_le_bytes(*count) as usize;
    if count > MAX_CHILD_WORDS || rest.len() != 8 * count {
        return false;
    }
    out.clear();
    out.extend(
        rest.chunks_exact(8)
            .map(|c| u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])),
    );
    true
}

fn bridge_error(message: String) -> EnvError {
    EnvError::Bridge {
        message,
        stderr_tail: String::new(),
    }
}

fn unexpected(id: &str, tag: u8, what: &str) -> EnvError {
    bridge_error(format!(
        "{id}: the child answered {what} with a malformed frame (tag {:?})",
        char::from(tag)
    ))
}

/// A child that died, hung or broke the framing, `while` doing something.
fn from_child(id: &str, position: &str, e: ChildError) -> EnvError {
    match e {
        ChildError::Died {
            status,
            stderr_tail,
        } => EnvError::Bridge {
            message: format!("{id}: the Python child died {position}: {status}"),
            stderr_tail,
        },
        ChildError::Timeout { secs, stderr_tail } => EnvError::Bridge {
            message: format!("{id}: the Python child gave no answer in {secs} s {position}"),
            stderr_tail,
        },
        other => bridge_error(format!("{id}: {other} ({position})")),
    }
}

/// The last lines of a Python traceback (the raising frame and the exception).
fn traceback_tail(tb: &str) -> String {
    let lines: Vec<&str> = tb.trim_end().lines().collect();
    lines[lines.len().saturating_sub(8)..].join("\n")
}

/// An exception the child reported while serving a request.
fn remote_failure(id: &str, position: &str, payload: &[u8]) -> EnvError {
    match serde_json::from_slice::<ChildFailure>(payload) {
        Ok(f) => EnvError::Bridge {
            message: format!(
                "{id}: gymnasium raised {}: {} {position}",
                f.type_name, f.message
            ),
            stderr_tail: traceback_tail(&f.traceback),
        },
        Err(e) => bridge_error(format!("{id}: malformed error frame from the child: {e}")),
    }
}

/// The child could not import gymnasium or make the environment.
fn startup_failure(id: &str, python: &Path, payload: &[u8]) -> EnvError {
    let f: ChildFailure = match serde_json::from_slice(payload) {
        Ok(f) => f,
        Err(e) => return bridge_error(format!("{id}: malformed error frame from the child: {e}")),
    };
    let py = python.display();
    match f.kind.as_str() {
        "no_gymnasium" => bridge_error(format!(
            "{id}: the Python `{py}` cannot import gymnasium ({}: {}); install it with: \
             {py} -m pip install \"gymnasium=={GYMNASIUM_VERSION}\"",
            f.type_name, f.message
        )),
        "make" => bridge_error(format!(
            "{id}: gymnasium cannot make it: {}: {}",
            f.type_name, f.message
        )),
        _ => EnvError::Bridge {
            message: format!("{id}: the child failed to start: {}", f.message),
            stderr_tail: traceback_tail(&f.traceback),
        },
    }
}
