//! Every training hyperparameter in one serde struct (defaults from design/paper.md), its TOML
//! file form (`--config FILE.toml`), and the clap flags that override it (defaults < TOML < flags).

use super::env::ObsMode;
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
    /// return is above 100.
    Paper,
}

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
    /// Output name read from the circuit (`--logits NAME`).
    pub logits: String,
    /// Environment: `cartpole`.
    pub env: String,
    /// Fock cutoff override for the circuit (0: the file's `cutoff_dim`).
    pub cutoff: usize,
    pub agents: usize,
    pub episodes: usize,
    pub seed: u64,
    /// Episode time limit: 200 (CartPole-v0, the paper) or 500 (v1).
    pub horizon: usize,
    /// `restricted` (pole angle, angular velocity: the paper) or `full`.
    pub obs: ObsMode,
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
            env: "cartpole".into(),
            cutoff: 0,
            agents: 20,
            episodes: 1000,
            seed: 0,
            horizon: 200,
            obs: ObsMode::Restricted,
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
    /// Parse a TOML file (unknown keys are an error; missing keys take the defaults).
    pub fn from_toml_str(s: &str) -> Result<Self, String> {
        toml::from_str(s).map_err(|e| e.to_string())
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
        if self.horizon == 0 {
            bad.push("horizon must be >= 1");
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

/// Flags of `cvc train`: each hyperparameter overrides the TOML file and the defaults.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct TrainArgs {
    /// Circuit file (`.cv`) for the photonic policy.
    pub circuit: Option<PathBuf>,
    /// TOML file with any of the config keys.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue an interrupted run in DIR (only --episodes may change).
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
    #[arg(long)]
    pub label: Option<String>,
    /// `circuit` or `mlp:H` (classical obs-H-2 actor; `mlp:8` is the paper's baseline).
    #[arg(long)]
    pub policy: Option<String>,
    /// Circuit output used as the logits.
    #[arg(long)]
    pub logits: Option<String>,
    /// Environment (`cartpole`).
    #[arg(long)]
    pub env: Option<String>,
    /// Fock cutoff for the circuit (overrides its `cutoff_dim`; 0 keeps the file's).
    #[arg(long)]
    pub cutoff: Option<usize>,
    #[arg(long)]
    pub agents: Option<usize>,
    #[arg(long)]
    pub episodes: Option<usize>,
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long)]
    pub horizon: Option<usize>,
    #[arg(long, value_parser = parse_obs)]
    pub obs: Option<ObsMode>,
    #[arg(long)]
    pub tau: Option<f64>,
    #[arg(long)]
    pub actor_lr: Option<f64>,
    #[arg(long)]
    pub critic_lr: Option<f64>,
    #[arg(long)]
    pub critic_hidden: Option<usize>,
    #[arg(long)]
    pub adam_beta1: Option<f64>,
    #[arg(long)]
    pub adam_beta2: Option<f64>,
    #[arg(long)]
    pub adam_eps: Option<f64>,
    #[arg(long)]
    pub clip_eps: Option<f64>,
    #[arg(long)]
    pub beta: Option<f64>,
    #[arg(long)]
    pub c2: Option<f64>,
    #[arg(long)]
    pub alpha: Option<f64>,
    #[arg(long)]
    pub gamma: Option<f64>,
    #[arg(long)]
    pub lam: Option<f64>,
    #[arg(long)]
    pub epochs: Option<usize>,
    #[arg(long)]
    pub minibatch: Option<usize>,
    #[arg(long)]
    pub normalize_adv: Option<bool>,
    #[arg(long)]
    pub memory_size: Option<usize>,
    #[arg(long)]
    pub update_every: Option<usize>,
    #[arg(long)]
    pub checkpoint_every: Option<usize>,
    #[arg(long, value_enum)]
    pub filter: Option<Filter>,
}

fn parse_obs(s: &str) -> Result<ObsMode, String> {
    match s {
        "restricted" => Ok(ObsMode::Restricted),
        "full" => Ok(ObsMode::Full),
        _ => Err(format!(
            "unknown observation mode `{s}` (restricted | full)"
        )),
    }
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
            env,
            cutoff,
            agents,
            episodes,
            seed,
            horizon,
            obs,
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
