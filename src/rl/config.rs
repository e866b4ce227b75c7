//! Every training hyperparameter in one serde struct (defaults: the paper's, see
//! docs/reproduction.md), its TOML file form (`--config FILE.toml`), the mapping of older runs'
//! settings to the current ones, and the clap flags that override it (defaults < TOML < flags).

use super::ppo::PpoParams;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How the paper's agent filter is applied in the summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
    /// Fock cutoff override for the circuit (0: the file's `cutoff_dim`).
    pub cutoff: usize,
    pub agents: usize,
    pub episodes: usize,
    pub seed: u64,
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
            cutoff: 0,
            agents: 20,
            episodes: 1000,
            seed: 0,
            horizon: 0,
            obs: String::new(),
            num_envs: 1,
            log_std_init: 0.0,
            tau: 1.0,
            actor_lr: 0.01,
            critic_lr: 0.005,
            critic_hidden: 32,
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

    /// Reject settings the trainer cannot run with.
    pub fn validate(&self) -> Result<(), String> {
        let mut bad = Vec::new();
        if self.agents == 0 {
            bad.push("agents must be >= 1");
        }
        if self.num_envs == 0 {
            bad.push("num_envs must be >= 1");
        }
        if self.num_envs > MAX_NUM_ENVS {
            bad.push("num_envs must be <= 1024");
        }
        if self.filter == Filter::Paper && self.env != PAPER_ENV {
            bad.push(
                "filter = \"paper\" is the paper's protocol for its task (return 100 at \
                 episode 500 on CartPole-v0); use filter = \"none\" for other environments",
            );
        }
        if self.minibatch == 0 {
            bad.push("minibatch must be >= 1");
        }
        if self.critic_hidden == 0 {
            bad.push("critic_hidden must be >= 1");
        }
        if self.memory_size == 0 {
            bad.push("memory_size must be >= 1");
        }
        if self.update_every > self.memory_size {
            bad.push("update_every must not exceed memory_size");
        }
        if self.update_every == 0 && self.horizon > self.memory_size {
            bad.push("horizon must not exceed memory_size when updating per episode");
        }
        if !self.log_std_init.is_finite() {
            bad.push("log_std_init must be finite");
        }
        if !(self.tau.is_finite() && self.tau > 0.0) {
            bad.push("tau must be > 0");
        }
        if self.seed > i64::MAX as u64 {
            bad.push("seed must be < 2^63 (it is stored in TOML)");
        }
        if self.checkpoint_every == 0 {
            bad.push("checkpoint_every must be >= 1");
        }
        for (name, v) in [
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
            ("adam_eps", self.adam_eps),
            ("clip_eps", self.clip_eps),
            ("beta", self.beta),
            ("c2", self.c2),
            ("alpha", self.alpha),
            ("gamma", self.gamma),
            ("lam", self.lam),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("{name} must be a finite number >= 0 (got {v})"));
            }
        }
        if bad.is_empty() {
            Ok(())
        } else {
            Err(bad.join("; "))
        }
    }
}

/// The most environment copies per agent (`num_envs`), so buffers sized by it stay bounded.
pub const MAX_NUM_ENVS: usize = 1024;

/// Flags of `cvc train`: each hyperparameter overrides the TOML file and the defaults.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct TrainArgs {
    /// Circuit file (`.cv`) for the photonic policy (default: the paper's re-uploading circuit).
    pub circuit: Option<PathBuf>,
    /// TOML file with any of the config keys (flags override it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue an interrupted run in DIR (only --episodes and --filter may change).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Run directory (default: the first of runs/<label>, runs/<label>-2, ... not yet used).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (0: all cores). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Hide the progress bars.
    #[arg(long)]
    pub no_progress: bool,
    /// Name of the run (the default run directory and the report's title).
    #[arg(long)]
    pub label: Option<String>,
    /// `circuit` (photonic actor) or `mlp:H` (classical obs-H-actions tanh actor; `mlp:8` is
    /// the paper's baseline).
    #[arg(long)]
    pub policy: Option<String>,
    /// Circuit output used as the logits (Discrete action spaces).
    #[arg(long, value_name = "NAME")]
    pub logits: Option<String>,
    /// Circuit output used as the Gaussian's mean (Box action spaces).
    #[arg(long, value_name = "NAME")]
    pub mean: Option<String>,
    /// Environment: a gymnasium id (CartPole-v0, CartPole-v1, Acrobot-v1, MountainCar-v0,
    /// MountainCarContinuous-v0, Pendulum-v1) or gym:ID for any gymnasium environment.
    #[arg(long, value_name = "ID")]
    pub env: Option<String>,
    /// Fock cutoff for the circuit (overrides its `cutoff_dim`; 0 keeps the file's).
    #[arg(long)]
    pub cutoff: Option<usize>,
    /// Independent agents, each with its own seed (derived from --seed).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Episodes per agent (over all its environment copies).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Run seed: with it every agent's run is bit-for-bit repeatable.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Episode time limit in steps (0: the environment's own).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Observation components the actor sees (`2,3`), or `all` (default: 2,3 on CartPole-v0,
    /// the paper's task; all elsewhere).
    #[arg(long, value_name = "LIST")]
    pub obs: Option<String>,
    /// Environment copies per agent, stepped in lockstep (results depend on it).
    #[arg(long)]
    pub num_envs: Option<usize>,
    /// Initial log standard deviation of the Gaussian policy (Box action spaces).
    #[arg(long, allow_negative_numbers = true)]
    pub log_std_init: Option<f64>,
    /// Logit temperature: Pr(a) = softmax(logits / tau).
    #[arg(long)]
    pub tau: Option<f64>,
    /// Adam learning rate of the actor.
    #[arg(long)]
    pub actor_lr: Option<f64>,
    /// Adam learning rate of the critic.
    #[arg(long)]
    pub critic_lr: Option<f64>,
    /// Hidden width of the tanh critic (obs-H-1).
    #[arg(long)]
    pub critic_hidden: Option<usize>,
    /// Adam's first-moment decay.
    #[arg(long)]
    pub adam_beta1: Option<f64>,
    /// Adam's second-moment decay.
    #[arg(long)]
    pub adam_beta2: Option<f64>,
    /// Adam's epsilon.
    #[arg(long)]
    pub adam_eps: Option<f64>,
    /// PPO clip range of the probability ratio.
    #[arg(long)]
    pub clip_eps: Option<f64>,
    /// Coefficient of the KL(pi || pi_old) penalty.
    #[arg(long)]
    pub beta: Option<f64>,
    /// Coefficient of the entropy bonus.
    #[arg(long)]
    pub c2: Option<f64>,
    /// Coefficient of the L2 penalty on the active gates' parameters.
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Discount factor.
    #[arg(long)]
    pub gamma: Option<f64>,
    /// GAE lambda.
    #[arg(long)]
    pub lam: Option<f64>,
    /// Passes over the collected transitions per update.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Minibatch size of the updates.
    #[arg(long)]
    pub minibatch: Option<usize>,
    /// Normalise the advantages over each update's batch (true / false).
    #[arg(long)]
    pub normalize_adv: Option<bool>,
    /// Transition buffer capacity (an update is forced when it is full).
    #[arg(long)]
    pub memory_size: Option<usize>,
    /// 0: update when an episode ends (with --num-envs N: when all N copies have ended
    /// theirs); N > 0: update every N transitions.
    #[arg(long)]
    pub update_every: Option<usize>,
    /// Checkpoint every K episodes (and always at the end).
    #[arg(long)]
    pub checkpoint_every: Option<usize>,
    /// Agent filter of summary.json's `kept` flag (`paper`: CartPole only).
    #[arg(long, value_enum)]
    pub filter: Option<Filter>,
}

impl TrainArgs {
    /// Apply every flag that was given on top of `cfg`.
    pub fn apply(&self, cfg: &mut Config) {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = &self.$f { cfg.$f = v.clone(); } )* };
        }
        set!(
            label,
            policy,
            logits,
            mean,
            env,
            cutoff,
            agents,
            episodes,
            seed,
            horizon,
            obs,
            num_envs,
            log_std_init,
            tau,
            actor_lr,
            critic_lr,
            critic_hidden,
            adam_beta1,
            adam_beta2,
            adam_eps,
            clip_eps,
            beta,
            c2,
            alpha,
            gamma,
            lam,
            epochs,
            minibatch,
            normalize_adv,
            memory_size,
            update_every,
            checkpoint_every,
            filter
        );
        if let Some(c) = &self.circuit {
            cfg.circuit = c.display().to_string();
        }
        cfg.normalize();
    }

    /// Defaults, then the TOML file, then the flags.
    pub fn resolve(&self) -> Result<Config, String> {
        let mut cfg = match &self.config {
            Some(p) => Config::from_toml_file(p)?,
            None => Config::default(),
        };
        self.apply(&mut cfg);
        cfg.validate()?;
        Ok(cfg)
    }
}
