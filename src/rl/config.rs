//! Every training hyperparameter in one serde struct (defaults: the paper's, see
//! docs/reproduction.md), its TOML file form (`--config FILE.toml`), and the mapping of older
//! runs' settings to the current ones. The flags that override it live in `cvc`'s command line
//! (defaults < TOML < flags).

use super::ppo::PpoParams;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How the paper's agent filter is applied in the summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Filter {
    /// Keep every agent.
    None,
    /// Drop agents whose return at episode 500 is below 100, and agents whose first-episode
    /// return is above 100 (the paper's protocol, defined for its task, CartPole-v0 only).
    Paper,
}

/// The environment of the paper's task, the default.
pub const PAPER_ENV: &str = "CartPole-v0";

/// The label a run gets when neither the flags nor the TOML name one: `cartpole` (the paper's
/// task, and every run before environments had ids) on CartPole, else the environment id in
/// lower case with `:` and `/` as `-` (`pendulum-v1`, `gym-lunarlander-v3`), so a run's default
/// directory says what it trained on.
pub fn default_label(env: &str) -> String {
    if env.starts_with("CartPole") {
        return "cartpole".into();
    }
    env.to_lowercase().replace([':', '/'], "-")
}
/// The observation components the paper's agent sees: (pole angle, pole angular velocity).
pub const PAPER_OBS: &str = "2,3";

/// The fully resolved configuration of a training run (written to `RUN/config.toml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Free-form name of the run.
    pub label: String,
    /// `circuit` (photonic actor from a `.cv` file) or `mlp:H` (classical 2-H-2 actor).
    pub policy: String,
    /// Circuit file for `policy = "circuit"` (empty: the embedded default circuit).
    pub circuit: String,
    /// Output read from the circuit as the logits of a Discrete action space (`--logits NAME`).
    pub logits: String,
    /// Output read from the circuit as the mean of a Box action space (`--mean NAME`).
    pub mean: String,
    /// gymnasium id of a native environment (`CartPole-v0`, `Pendulum-v1`, ...) or `gym:ID`
    /// for any gymnasium environment through the bridge.
    pub env: String,
    /// The Python interpreter that serves `gym:` environments (`--python`; `None`: `CVC_PYTHON`,
    /// else `python3`). A property of the machine, not of the run: never written to
    /// `config.toml`, so a resumed run names it again (or finds it in `CVC_PYTHON`).
    #[serde(skip)]
    pub python: Option<std::path::PathBuf>,
    /// Fock cutoff override for the circuit (0: the file's `cutoff_dim`).
    pub cutoff: usize,
    /// The circuit's operators: `sf` (Strawberry Fields' decompositions) or `exact`
    /// ([`crate::exec::Operators`]). Left out of `config.toml` when `sf`.
    #[serde(skip_serializing_if = "is_sf")]
    pub operators: String,
    pub agents: usize,
    pub episodes: usize,
    pub seed: u64,
    /// Place of the run's first agent in the seed stream of `seed`: agent i is seeded
    /// `agent_seed(seed, first_agent + i)`, so a one-agent run with `first_agent = k` is agent
    /// k of a larger run bit for bit (a sweep trains one agent per trial this way). Left out of
    /// `config.toml` when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub first_agent: usize,
    /// Episode time limit in steps (0: the environment's own, e.g. 200 for CartPole-v0).
    pub horizon: usize,
    /// Observation components the actor sees, as indices into the environment's observation
    /// (`2,3`), `all`, or empty: the paper's `2,3` on CartPole-v0 and `all` elsewhere.
    pub obs: String,
    /// Copies of the environment per agent, stepped in lockstep (the policy is evaluated on
    /// the batch of their observations in one call).
    pub num_envs: usize,
    /// Initial log standard deviation of the Gaussian policy (Box action spaces).
    pub log_std_init: f64,
    /// Logit temperature: `Pr(a) = softmax(logits / tau)`.
    pub tau: f64,
    pub actor_lr: f64,
    pub critic_lr: f64,
    /// Hidden width of the tanh critic (obs-H-1).
    pub critic_hidden: usize,
    /// What the critic sees of an observation: `raw` (the actor's view as it is) or `bounds`
    /// (each component with finite Box bounds mapped affinely onto [-1, 1],
    /// [`crate::rl::ppo::CriticInput::from_bounds`]). Left out of `config.toml` when `raw`.
    #[serde(skip_serializing_if = "is_raw")]
    pub critic_input: String,
    pub adam_beta1: f64,
    pub adam_beta2: f64,
    pub adam_eps: f64,
    pub clip_eps: f64,
    /// KL penalty coefficient.
    pub beta: f64,
    /// Entropy bonus coefficient.
    pub c2: f64,
    /// L2 coefficient on the policy's masked (active-gate) parameters.
    pub alpha: f64,
    pub gamma: f64,
    /// GAE lambda.
    pub lam: f64,
    pub epochs: usize,
    pub minibatch: usize,
    pub normalize_adv: bool,
    /// Transition buffer capacity.
    pub memory_size: usize,
    /// 0: update at the end of every episode; N > 0: update every N transitions.
    pub update_every: usize,
    /// Checkpoint every K episodes (and always at the end).
    pub checkpoint_every: usize,
    pub filter: Filter,
    /// The hardware noise model applied to the circuit when it is compiled, and the shots per
    /// output estimate (`[noise]`; default: none, exact expectations). See docs/noise.md.
    pub noise: crate::ir::noise::NoiseModel,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            label: "cartpole".into(),
            policy: "circuit".into(),
            circuit: String::new(),
            logits: "logits".into(),
            mean: "mean".into(),
            env: PAPER_ENV.into(),
            python: None,
            cutoff: 0,
            operators: "sf".into(),
            agents: 20,
            episodes: 1000,
            seed: 0,
            first_agent: 0,
            horizon: 0,
            obs: String::new(),
            num_envs: 1,
            log_std_init: 0.0,
            tau: 1.0,
            actor_lr: 0.01,
            critic_lr: 0.005,
            critic_hidden: 32,
            critic_input: "raw".into(),
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            clip_eps: 0.2,
            beta: 0.1,
            c2: 0.01,
            alpha: 0.075,
            gamma: 0.99,
            lam: 0.95,
            epochs: 4,
            minibatch: 8,
            normalize_adv: true,
            memory_size: 10_000,
            update_every: 0,
            checkpoint_every: 50,
            filter: Filter::None,
            noise: crate::ir::noise::NoiseModel::default(),
        }
    }
}

impl Config {
    /// Parse a TOML file (unknown keys are an error; missing keys take the defaults; the
    /// settings of older runs are mapped to the current ones, see [`Config::normalize`]).
    pub fn from_toml_str(s: &str) -> Result<Self, String> {
        let mut cfg: Config = toml::from_str(s).map_err(|e| e.to_string())?;
        cfg.normalize();
        Ok(cfg)
    }

    /// Map the settings older runs wrote to their current form, so their `config.toml` and
    /// checkpoints keep working: `env = "cartpole"` was CartPole with the configured horizon
    /// (CartPole-v1 at 500 steps, CartPole-v0 otherwise; the horizon stays explicit, so the
    /// dynamics and time limit are unchanged), `obs = "restricted"` the components `2,3` and
    /// `obs = "full"` all four.
    pub fn normalize(&mut self) {
        if self.env == "cartpole" {
            self.env = if self.horizon == 500 {
                "CartPole-v1".into()
            } else {
                PAPER_ENV.into()
            };
        }
        match self.obs.as_str() {
            "restricted" => self.obs = PAPER_OBS.into(),
            "full" => self.obs = "all".into(),
            _ => {}
        }
    }

    /// The observation components the actor sees, as indices into an observation of
    /// `obs_len` values (`None`: all of them, in order). `discrete` says the observation
    /// space is Discrete (fed one-hot; no components to select).
    pub fn obs_components(
        &self,
        obs_len: usize,
        discrete: bool,
    ) -> Result<Option<Vec<usize>>, String> {
        let text = match self.obs.trim() {
            "" if self.env == PAPER_ENV => PAPER_OBS,
            "" | "all" => return Ok(None),
            t => t,
        };
        if discrete {
            return Err(format!(
                "obs = `{text}`: {} has a Discrete observation (fed one-hot), there are no \
                 components to select; use `all`",
                self.env
            ));
        }
        let mut picked = Vec::new();
        for part in text.split(',') {
            let i: usize = part.trim().parse().map_err(|_| {
                format!("obs = `{text}`: expected component indices like `2,3`, or `all`")
            })?;
            if i >= obs_len {
                return Err(format!(
                    "obs = `{text}`: component {i} does not exist ({} observations have {obs_len} \
                     components, 0..{})",
                    self.env,
                    obs_len.saturating_sub(1)
                ));
            }
            picked.push(i);
        }
        Ok(Some(picked))
    }

    pub fn from_toml_file(path: &Path) -> Result<Self, String> {
        let s = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::from_toml_str(&s).map_err(|e| format!("{}: {e}", path.display()))
    }

    pub fn to_toml(&self) -> Result<String, String> {
        toml::to_string(self).map_err(|e| e.to_string())
    }

    /// The PPO update's parameters.
    pub fn ppo(&self) -> PpoParams {
        PpoParams {
            clip_eps: self.clip_eps,
            beta: self.beta,
            c2: self.c2,
            alpha: self.alpha,
            gamma: self.gamma,
            lam: self.lam,
            epochs: self.epochs,
            minibatch: self.minibatch,
            normalize_adv: self.normalize_adv,
        }
    }

    /// Reject settings the trainer cannot run with or that have no meaning, every one of
    /// them (TOML and flags alike) before anything is written; each message names the
    /// setting, its valid range and the value given.
    pub fn validate(&self) -> Result<(), String> {
        let mut bad: Vec<String> = Vec::new();
        let mut need = |ok: bool, msg: String| {
            if !ok {
                bad.push(msg);
            }
        };
        need(
            (1..=MAX_AGENTS).contains(&self.agents),
            format!("agents must be in 1..={MAX_AGENTS} (got {})", self.agents),
        );
        need(
            self.first_agent.checked_add(self.agents).is_some(),
            format!(
                "first_agent + agents must fit in 64 bits (got {} + {})",
                self.first_agent, self.agents
            ),
        );
        need(
            crate::exec::Operators::parse(&self.operators).is_some(),
            format!(
                "operators must be \"sf\" or \"exact\" (got \"{}\")",
                self.operators
            ),
        );
        need(
            matches!(self.critic_input.as_str(), "raw" | "bounds"),
            format!(
                "critic_input must be \"raw\" or \"bounds\" (got \"{}\")",
                self.critic_input
            ),
        );
        need(
            self.episodes >= 1,
            "episodes must be >= 1 (got 0: a run without episodes has no results)".into(),
        );
        need(
            (1..=MAX_NUM_ENVS).contains(&self.num_envs),
            format!(
                "num_envs must be in 1..={MAX_NUM_ENVS} (got {})",
                self.num_envs
            ),
        );
        need(
            !(self.filter == Filter::Paper && self.env != PAPER_ENV),
            "filter = \"paper\" is the paper's protocol for its task (return 100 at episode 500 \
             on CartPole-v0); use filter = \"none\" for other environments"
                .into(),
        );
        for (name, v) in [
            ("epochs", self.epochs),
            ("minibatch", self.minibatch),
            ("critic_hidden", self.critic_hidden),
            ("memory_size", self.memory_size),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            need(v >= 1, format!("{name} must be >= 1 (got {v})"));
        }
        need(
            self.update_every <= self.memory_size,
            format!(
                "update_every must be in 0..=memory_size ({}) (got {})",
                self.memory_size, self.update_every
            ),
        );
        need(
            !(self.update_every == 0 && self.horizon > self.memory_size),
            format!(
                "horizon must not exceed memory_size ({}) when updating per episode (got {})",
                self.memory_size, self.horizon
            ),
        );
        need(
            self.seed <= i64::MAX as u64,
            format!(
                "seed must be in 0..2^63 (it is stored in TOML) (got {})",
                self.seed
            ),
        );
        need(
            self.log_std_init.is_finite(),
            format!(
                "log_std_init must be a finite number (got {})",
                self.log_std_init
            ),
        );
        // Real-valued settings: (name, value, low, low inclusive, high, high inclusive).
        let inf = f64::INFINITY;
        for (name, v, lo, lo_in, hi, hi_in) in [
            ("tau", self.tau, 0.0, false, inf, false),
            ("actor_lr", self.actor_lr, 0.0, false, inf, false),
            ("critic_lr", self.critic_lr, 0.0, false, inf, false),
            // Adam's moment decays: beta = 1 never forgets the first step and divides by
            // 1 - beta^t = 0 in the bias correction.
            ("adam_beta1", self.adam_beta1, 0.0, true, 1.0, false),
            ("adam_beta2", self.adam_beta2, 0.0, true, 1.0, false),
            ("adam_eps", self.adam_eps, 0.0, false, inf, false),
            // The ratio is clipped to [1 - eps, 1 + eps]: eps = 0 never moves the policy.
            ("clip_eps", self.clip_eps, 0.0, false, inf, false),
            ("beta", self.beta, 0.0, true, inf, false),
            ("c2", self.c2, 0.0, true, inf, false),
            ("alpha", self.alpha, 0.0, true, inf, false),
            // A discount and GAE's lambda weigh future terms: both in [0, 1].
            ("gamma", self.gamma, 0.0, true, 1.0, true),
            ("lam", self.lam, 0.0, true, 1.0, true),
        ] {
            let above = if lo_in { v >= lo } else { v > lo };
            let below = if hi_in { v <= hi } else { v < hi };
            if !(v.is_finite() && above && below) {
                let range = match (hi == inf, lo_in) {
                    (true, true) => format!("a finite number >= {lo}"),
                    (true, false) => format!("a finite number > {lo}"),
                    (false, _) => format!(
                        "in {}{lo}, {hi}{}",
                        if lo_in { '[' } else { '(' },
                        if hi_in { ']' } else { ')' }
                    ),
                };
                need(false, format!("{name} must be {range} (got {v})"));
            }
        }
        if bad.is_empty() {
            Ok(())
        } else {
            Err(bad.join("; "))
        }
    }
}

/// The most agents one run trains (each gets its own directory and summary entry).
pub const MAX_AGENTS: usize = 10_000;

fn is_zero(n: &usize) -> bool {
    *n == 0
}

fn is_sf(s: &str) -> bool {
    s == "sf"
}

fn is_raw(s: &str) -> bool {
    s == "raw"
}

/// The most environment copies per agent (`num_envs`), so buffers sized by it stay bounded.
pub const MAX_NUM_ENVS: usize = 1024;
