//! `cvc train`: its flags (one per config key, each overriding `--config` and the defaults),
//! resolving the configuration (flags, `--config`, or a run's own config on `--resume`),
//! training with progress bars on a terminal, and the one-line summary.

use cvc::rl::config::{Config, Filter};
use cvc::rl::train;
use std::io::IsTerminal;
use std::path::PathBuf;

/// `--filter`: how the paper's agent filter is applied in summary.json.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum FilterArg {
    /// Keep every agent.
    None,
    /// Drop agents whose return at episode 500 is below 100, and agents whose first-episode
    /// return is above 100 (the paper's protocol; CartPole only).
    Paper,
}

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
    /// Refuse settings whose transition buffers (summed over the agents training at once)
    /// exceed this many bytes. Results do not depend on it.
    #[arg(long, default_value_t = train::DEFAULT_MAX_BYTES)]
    pub max_bytes: usize,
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
    /// The Python interpreter (with gymnasium) that serves gym:ID environments (default:
    /// $CVC_PYTHON, else python3).
    #[arg(long, value_name = "PATH")]
    pub python: Option<PathBuf>,
    /// Fock cutoff for the circuit (overrides its `cutoff_dim`; 0 keeps the file's).
    #[arg(long)]
    pub cutoff: Option<usize>,
    /// The circuit's operators: sf (Strawberry Fields' decompositions, the default) or exact.
    #[arg(long, value_name = "sf|exact")]
    pub operators: Option<String>,
    /// Independent agents, each with its own seed (derived from --seed).
    #[arg(long)]
    pub agents: Option<usize>,
    /// Episodes per agent (over all its environment copies).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Run seed: with it every agent's run is bit-for-bit repeatable.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Seed agent i as agent first_agent + i of --seed's stream (one agent of a larger run).
    #[arg(long)]
    pub first_agent: Option<usize>,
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
    /// What the critic sees: `raw` (the observations as the actor sees them) or `bounds`
    /// (each component with finite Box bounds mapped onto [-1, 1]; default: raw)
    #[arg(long, value_name = "raw|bounds")]
    pub critic_input: Option<String>,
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
    pub filter: Option<FilterArg>,
    /// The noise model's channels (`[noise]` in the config).
    #[command(flatten)]
    pub noise: super::NoiseArgs,
    /// Homodyne shots per output estimate in the policy (0: exact expectations).
    #[arg(long)]
    pub shots: Option<usize>,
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
            operators,
            agents,
            episodes,
            seed,
            first_agent,
            horizon,
            obs,
            num_envs,
            log_std_init,
            tau,
            actor_lr,
            critic_lr,
            critic_hidden,
            critic_input,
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
            checkpoint_every
        );
        if let Some(f) = self.filter {
            cfg.filter = match f {
                FilterArg::None => Filter::None,
                FilterArg::Paper => Filter::Paper,
            };
        }
        if let Some(c) = &self.circuit {
            cfg.circuit = c.display().to_string();
        }
        if let Some(p) = &self.python {
            cfg.python = Some(p.clone());
        }
        self.noise.apply(&mut cfg.noise);
        if let Some(n) = self.shots {
            cfg.noise.shots = n;
        }
        cfg.normalize();
    }

    /// Defaults, then the TOML file, then the flags.
    pub fn resolve(&self) -> Result<Config, String> {
        let mut cfg = match &self.config {
            Some(p) => Config::from_toml_file(p)?,
            None => Config::default(),
        };
        let toml_label = cfg.label != Config::default().label;
        self.apply(&mut cfg);
        if self.label.is_none() && !toml_label {
            cfg.label = cvc::rl::config::default_label(&cfg.env);
        }
        cfg.validate()?;
        cfg.noise.validate().map_err(|e| e.to_string())?;
        Ok(cfg)
    }
}

/// `cvc train`: exit 1 on bad flags, an unreadable circuit or a refused checkpoint.
pub fn train_command(args: TrainArgs) -> anyhow::Result<()> {
    let (cfg, run) = match &args.resume {
        Some(dir) => {
            if args.config.is_some() {
                anyhow::bail!("--resume takes the run's own config.toml; drop --config");
            }
            let mut cfg = train::load_run_config(dir)?;
            args.apply(&mut cfg);
            (cfg, dir.clone())
        }
        None => {
            let cfg = args.resolve().map_err(anyhow::Error::msg)?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| train::fresh_run_dir(&cfg.label));
            (cfg, out)
        }
    };
    let bars = train::BarProgress::new(
        cfg.agents,
        cfg.episodes,
        !args.no_progress && std::io::stderr().is_terminal(),
    );
    let opts = train::RunOptions {
        jobs: args.jobs,
        interrupt_after: None,
        max_bytes: args.max_bytes,
    };
    let summary = match &args.resume {
        Some(_) => train::resume(&cfg, &run, &opts, &bars)?,
        None => train::train(&cfg, &run, &opts, &bars)?,
    };
    let kept: Vec<_> = summary.agents_summary.iter().filter(|a| a.kept).collect();
    let n = kept.len().max(1) as f64;
    let ma = kept.iter().map(|a| a.final_ma20).sum::<f64>() / n;
    let cpu = kept.iter().map(|a| a.cpu_s).sum::<f64>() / n;
    println!(
        "{}: {} agents ({} kept) x {} episodes; mean final MA20 {:.1}; mean CPU {:.2} s/agent",
        run.display(),
        summary.agents,
        kept.len(),
        summary.episodes,
        ma,
        cpu
    );
    Ok(())
}
