//! Run orchestration: per-agent training loops (rayon, one task per agent, so results never
//! depend on --jobs), the run directory, checkpoints and resume, progress reporting, `eval`.

use super::adam::Adam;
use super::checkpoint::{self, AgentState, ChaChaState, CheckpointError};
use super::circuit_policy::{compile_source, CircuitPolicy, DEFAULT_CIRCUIT, DEFAULT_CIRCUIT_NAME};
use super::config::{Config, Filter};
use super::env::{CartPole, Env};
use super::log::{self, AgentSummary, CsvLog, EpisodeRow, Summary};
use super::mlp::{Mlp, MlpPolicy};
use super::policy::{argmax, log_softmax, sample_categorical, softmax, PolicyModel, Tempered};
use super::ppo::{self, Buffer, Scratch, UpdateStats};
use super::seed::{agent_seed, u64_to_unit};
use crate::ir::program::Program;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why training could not run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("{0}")]
    Policy(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("{0}")]
    Resume(String),
    #[error("run interrupted after episode {0}")]
    Interrupted(usize),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Receives per-agent progress; must be cheap (called once per episode).
pub trait Progress: Sync {
    fn start(&self, _agent: usize, _done: usize, _total: usize) {}
    fn episode(&self, _agent: usize, _episode: usize, _ma20: f64, _eps_per_s: f64) {}
    fn finish(&self, _agent: usize) {}
    /// Polled before every episode: `true` asks every agent to checkpoint where it is and stop
    /// (the run then ends with `TrainError::Interrupted` and `resume` continues it exactly).
    fn stop_requested(&self) -> bool {
        false
    }
}

/// Reports nothing.
pub struct NoProgress;
impl Progress for NoProgress {}

/// indicatif bars, one per agent. Hidden when stderr is not a terminal or `CI` is set.
pub struct BarProgress {
    _multi: indicatif::MultiProgress,
    bars: Vec<indicatif::ProgressBar>,
}

impl BarProgress {
    pub fn new(agents: usize, total: usize, visible: bool) -> Self {
        let hidden = !visible || std::env::var_os("CI").is_some();
        let target = if hidden {
            indicatif::ProgressDrawTarget::hidden()
        } else {
            indicatif::ProgressDrawTarget::stderr()
        };
        let multi = indicatif::MultiProgress::with_draw_target(target);
        let style = indicatif::ProgressStyle::with_template(
            "agent {prefix:>3} [{bar:30}] {pos:>5}/{len} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> ");
        let bars = (0..agents)
            .map(|i| {
                let b = multi.add(indicatif::ProgressBar::new(total as u64));
                b.set_style(style.clone());
                b.set_prefix(format!("{i:03}"));
                b
            })
            .collect();
        BarProgress {
            _multi: multi,
            bars,
        }
    }
}

impl Progress for BarProgress {
    fn start(&self, agent: usize, done: usize, _total: usize) {
        if let Some(b) = self.bars.get(agent) {
            b.set_position(done as u64);
        }
    }
    fn episode(&self, agent: usize, episode: usize, ma20: f64, eps_per_s: f64) {
        if let Some(b) = self.bars.get(agent) {
            b.set_position(episode as u64);
            b.set_message(format!("MA20 {ma20:6.1}  {eps_per_s:6.1} ep/s"));
        }
    }
    fn finish(&self, agent: usize) {
        if let Some(b) = self.bars.get(agent) {
            b.finish();
        }
    }
}

/// Options that do not change results.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Worker threads; 0 = rayon's default (all cores).
    pub jobs: usize,
    /// Test hook simulating a kill: stop every agent after this many episodes, without the
    /// final checkpoint or summary (returns `TrainError::Interrupted`).
    pub interrupt_after: Option<usize>,
}

/// Build the environment named by `cfg.env`, its resets seeded by `seed`. New environments
/// (including ones served by an external process) are added here, not in the trainer.
pub fn build_env(cfg: &Config, seed: u64) -> Result<Box<dyn Env>, TrainError> {
    match cfg.env.as_str() {
        "cartpole" => Ok(Box::new(CartPole::new(seed, cfg.horizon, cfg.obs))),
        other => Err(TrainError::Config(format!(
            "unknown environment `{other}` (available: cartpole)"
        ))),
    }
}

/// Build the actor for `cfg.policy`.
///
/// `mlp:H`: a Glorot-initialised obs-H-actions tanh MLP. `circuit`: compiles `cfg.circuit` (or
/// the embedded `circuits/cartpole_reupload.cv`) at `cfg.cutoff` (0: the file's), feeds the
/// observation to its `input`, reads output `cfg.logits`, draws params from their `~ init`
/// with `rng`; its `l2_mask` marks the active-gate magnitudes. `tau != 1` wraps either.
pub fn build_policy(
    cfg: &Config,
    obs_dim: usize,
    num_actions: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Box<dyn PolicyModel>, TrainError> {
    if let Some(h) = cfg.policy.strip_prefix("mlp:") {
        let hidden: usize = h.parse().ok().filter(|&n| n > 0).ok_or_else(|| {
            TrainError::Policy(format!(
                "policy `{}`: expected mlp:H with H >= 1",
                cfg.policy
            ))
        })?;
        let net = Mlp::glorot(obs_dim, hidden, num_actions, rng);
        let p: Box<dyn PolicyModel> = Box::new(MlpPolicy { net });
        return Ok(if cfg.tau == 1.0 {
            p
        } else {
            Box::new(Tempered::new(p, cfg.tau))
        });
    }
    if cfg.policy == "circuit" {
        let program = circuit_program(cfg)?;
        let cutoff = (cfg.cutoff > 0).then_some(cfg.cutoff);
        let p: Box<dyn PolicyModel> = Box::new(
            CircuitPolicy::new(&program, &cfg.logits, cutoff, obs_dim, num_actions, rng)
                .map_err(|e| TrainError::Policy(format!("{}: {e}", circuit_name(cfg))))?,
        );
        return Ok(if cfg.tau == 1.0 {
            p
        } else {
            Box::new(Tempered::new(p, cfg.tau))
        });
    }
    Err(TrainError::Policy(format!(
        "unknown policy `{}` (expected `circuit` or `mlp:H`)",
        cfg.policy
    )))
}

/// The circuit file a config names, or the embedded default's name.
fn circuit_name(cfg: &Config) -> String {
    if cfg.circuit.is_empty() {
        DEFAULT_CIRCUIT_NAME.to_string()
    } else {
        cfg.circuit.clone()
    }
}

/// Source text of the configured circuit (`cfg.circuit`, or the embedded re-uploading one).
pub fn circuit_source(cfg: &Config) -> Result<String, TrainError> {
    if cfg.circuit.is_empty() {
        return Ok(DEFAULT_CIRCUIT.to_string());
    }
    let p = Path::new(&cfg.circuit);
    std::fs::read_to_string(p).map_err(io(p))
}

/// Compiles the configured circuit to the IR (diagnostics rendered into the error).
fn circuit_program(cfg: &Config) -> Result<Program, TrainError> {
    let text = circuit_source(cfg)?;
    compile_source(&circuit_name(cfg), &text).map_err(TrainError::Policy)
}

/// CPU seconds consumed by the calling thread (each agent runs on one rayon thread).
pub fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid pointer we pass.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc == 0 {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        0.0
    }
}

fn chacha_state(r: &ChaCha8Rng) -> ChaChaState {
    ChaChaState {
        seed: r.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
        stream: r.get_stream(),
        word_pos: r.get_word_pos().to_string(),
    }
}

fn chacha_restore(s: &ChaChaState) -> Result<ChaCha8Rng, String> {
    let bytes: Vec<u8> = (0..s.seed.len() / 2)
        .map(|i| u8::from_str_radix(s.seed.get(2 * i..2 * i + 2).unwrap_or("zz"), 16))
        .collect::<Result<_, _>>()
        .map_err(|_| "rng seed is not hex".to_string())?;
    let seed: [u8; 32] = bytes
        .try_into()
        .map_err(|_| "rng seed must be 32 bytes".to_string())?;
    let pos: u128 = s
        .word_pos
        .parse()
        .map_err(|_| "rng word_pos is not a number".to_string())?;
    let mut r = ChaCha8Rng::from_seed(seed);
    r.set_stream(s.stream);
    r.set_word_pos(pos);
    Ok(r)
}

/// A live agent.
struct Agent {
    state_agent: usize,
    seed: u64,
    episode: usize,
    actor: Box<dyn PolicyModel>,
    critic: Mlp,
    actor_opt: Adam,
    critic_opt: Adam,
    rng: ChaCha8Rng,
    env: Box<dyn Env>,
    buffer: Buffer,
    returns: Vec<f64>,
    skipped: u64,
    cpu0: f64,
    wall0: f64,
}

impl Agent {
    fn fresh(cfg: &Config, agent: usize) -> Result<Self, TrainError> {
        let seed = agent_seed(cfg.seed, agent);
        let env = build_env(cfg, seed)?;
        let (od, na) = (env.obs_dim(), env.num_actions());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let actor = build_policy(cfg, od, na, &mut rng)?;
        let critic = Mlp::glorot(od, cfg.critic_hidden, 1, &mut rng);
        let actor_opt = Adam::new(
            actor.num_params(),
            cfg.actor_lr,
            cfg.adam_beta1,
            cfg.adam_beta2,
            cfg.adam_eps,
        );
        let critic_opt = Adam::new(
            critic.params().len(),
            cfg.critic_lr,
            cfg.adam_beta1,
            cfg.adam_beta2,
            cfg.adam_eps,
        );
        let cap = if cfg.update_every > 0 {
            cfg.update_every
        } else {
            cfg.horizon
        };
        Ok(Agent {
            state_agent: agent,
            seed,
            episode: 0,
            actor,
            critic,
            actor_opt,
            critic_opt,
            rng,
            env,
            buffer: Buffer::new(od, na, cap),
            returns: Vec::with_capacity(cfg.episodes),
            skipped: 0,
            cpu0: 0.0,
            wall0: 0.0,
        })
    }

    fn from_state(cfg: &Config, st: AgentState, path: &Path) -> Result<Self, TrainError> {
        let bad = |r: String| TrainError::Resume(format!("{}: {r}", path.display()));
        let mut a = Agent::fresh(cfg, st.agent)?;
        if st.seed != a.seed {
            return Err(bad(format!(
                "agent seed {} does not match the run's {}",
                st.seed, a.seed
            )));
        }
        if st.actor_params.len() != a.actor.num_params()
            || st.critic_params.len() != a.critic.params().len()
            || st.actor_opt.m.len() != st.actor_params.len()
            || st.actor_opt.v.len() != st.actor_params.len()
            || st.critic_opt.m.len() != st.critic_params.len()
            || st.critic_opt.v.len() != st.critic_params.len()
        {
            return Err(bad(
                "parameter counts do not match the configured policy".into()
            ));
        }
        let b = &st.buffer;
        let (od, na) = (a.env.obs_dim(), a.env.num_actions());
        let n = b.actions.len();
        let buffer_ok = (n == 0 || (b.obs_dim == od && b.num_actions == na))
            && b.obs.len() == n * b.obs_dim
            && b.next_obs.len() == n * b.obs_dim
            && b.old_logp.len() == n * b.num_actions
            && b.rewards.len() == n
            && b.terminated.len() == n
            && b.ends.len() == n
            && b.actions.iter().all(|&x| x < na);
        if !buffer_ok {
            return Err(bad(
                "buffered transitions are inconsistent with the environment".into(),
            ));
        }
        if st.returns.len() != st.episode {
            return Err(bad(
                "returns history does not match the episode counter".into()
            ));
        }
        a.actor.set_params(&st.actor_params);
        a.critic.set_params(&st.critic_params);
        a.actor_opt = st.actor_opt;
        a.critic_opt = st.critic_opt;
        a.rng = chacha_restore(&st.rng).map_err(bad)?;
        a.env.set_rng_words(&st.env_rng).map_err(bad)?;
        a.buffer = st.buffer;
        a.buffer.obs_dim = od;
        a.buffer.num_actions = na;
        a.episode = st.episode;
        a.returns = st.returns;
        a.skipped = st.skipped_updates;
        a.cpu0 = st.cpu_s;
        a.wall0 = st.wall_s;
        Ok(a)
    }

    fn snapshot(&self, cfg: &Config, cpu_s: f64, wall_s: f64) -> AgentState {
        AgentState {
            config: cfg.clone(),
            agent: self.state_agent,
            seed: self.seed,
            episode: self.episode,
            actor_params: self.actor.params().to_vec(),
            critic_params: self.critic.params().to_vec(),
            actor_opt: self.actor_opt.clone(),
            critic_opt: self.critic_opt.clone(),
            rng: chacha_state(&self.rng),
            env_rng: self.env.rng_words(),
            buffer: self.buffer.clone(),
            returns: self.returns.clone(),
            skipped_updates: self.skipped,
            cpu_s,
            wall_s,
        }
    }
}

/// Run directory of agent `i`.
pub fn agent_dir(run: &Path, i: usize) -> PathBuf {
    run.join(format!("agent_{i:03}"))
}

fn merge_stats(acc: &mut Option<(UpdateStats, usize)>, s: &UpdateStats) {
    if s.steps == 0 {
        return;
    }
    let e = acc.get_or_insert((UpdateStats::default(), 0));
    e.0.policy_loss += s.policy_loss;
    e.0.value_loss += s.value_loss;
    e.0.entropy += s.entropy;
    e.0.approx_kl += s.approx_kl;
    e.0.clip_fraction += s.clip_fraction;
    e.1 += 1;
}

/// Train one agent to `cfg.episodes`, starting fresh or from its checkpoint.
fn run_agent(
    cfg: &Config,
    run: &Path,
    i: usize,
    resume: bool,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<AgentSummary, TrainError> {
    let dir = agent_dir(run, i);
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let ckpt = dir.join("checkpoint.json");
    let csv_path = dir.join("episodes.csv");
    let (mut a, mut csv) = if resume && ckpt.exists() {
        let st = checkpoint::load(&ckpt)?;
        if st.agent != i {
            return Err(TrainError::Resume(format!(
                "{}: belongs to agent {}",
                ckpt.display(),
                st.agent
            )));
        }
        let rows = st.episode;
        if rows > cfg.episodes {
            return Err(TrainError::Resume(format!(
                "{}: already has {rows} episodes, more than the {} requested",
                ckpt.display(),
                cfg.episodes
            )));
        }
        let a = Agent::from_state(cfg, st, &ckpt)?;
        (a, CsvLog::resume(&csv_path, rows).map_err(io(&csv_path))?)
    } else {
        (
            Agent::fresh(cfg, i)?,
            CsvLog::create(&csv_path).map_err(io(&csv_path))?,
        )
    };
    let p = cfg.ppo();
    let mut scratch = Scratch::default();
    let (od, na) = (a.env.obs_dim(), a.env.num_actions());
    let mut obs = vec![0.0; od];
    let mut next = vec![0.0; od];
    let mut z = vec![0.0; na];
    let mut logp = vec![0.0; na];
    let mut probs = vec![0.0; na];
    let cpu_start = thread_cpu_s();
    let wall_start = Instant::now();
    let start_ep = a.episode;
    progress.start(i, a.episode, cfg.episodes);
    let elapsed = |a: &Agent| {
        (
            a.cpu0 + thread_cpu_s() - cpu_start,
            a.wall0 + wall_start.elapsed().as_secs_f64(),
        )
    };
    while a.episode < cfg.episodes {
        if opts.interrupt_after == Some(a.episode) {
            return Err(TrainError::Interrupted(a.episode));
        }
        if progress.stop_requested() {
            let (cpu_s, wall_s) = elapsed(&a);
            checkpoint::save(&ckpt, &a.snapshot(cfg, cpu_s, wall_s))?;
            return Err(TrainError::Interrupted(a.episode));
        }
        a.env.reset(&mut obs);
        let (mut ret, mut len) = (0.0, 0usize);
        let mut stats: Option<(UpdateStats, usize)> = None;
        let mut skipped_ep = 0u64;
        loop {
            a.actor.logits(&obs, &mut z);
            log_softmax(&z, &mut logp);
            softmax(&z, &mut probs);
            let act = sample_categorical(&probs, u64_to_unit(a.rng.next_u64()));
            let st = a.env.step(act, &mut next);
            let done = st.terminated || st.truncated;
            a.buffer
                .push(&obs, act, &logp, st.reward, &next, st.terminated, done);
            ret += st.reward;
            len += 1;
            let full = cfg.update_every > 0 && a.buffer.len() >= cfg.update_every;
            let episode_end = cfg.update_every == 0 && done;
            if full || episode_end {
                let s = ppo::update(
                    a.actor.as_mut(),
                    &mut a.critic,
                    &mut a.actor_opt,
                    &mut a.critic_opt,
                    &a.buffer,
                    &p,
                    &mut a.rng,
                    &mut scratch,
                );
                a.buffer.clear();
                skipped_ep += s.skipped as u64;
                merge_stats(&mut stats, &s);
            }
            std::mem::swap(&mut obs, &mut next);
            if done {
                break;
            }
        }
        a.episode += 1;
        a.skipped += skipped_ep;
        a.returns.push(ret);
        let (cpu_s, wall_s) = elapsed(&a);
        let mean = |f: fn(&UpdateStats) -> f64| stats.map(|(s, n)| f(&s) / n as f64);
        let row = EpisodeRow {
            episode: a.episode,
            ret,
            length: len,
            policy_loss: mean(|s| s.policy_loss),
            value_loss: mean(|s| s.value_loss),
            entropy: mean(|s| s.entropy),
            approx_kl: mean(|s| s.approx_kl),
            clip_fraction: mean(|s| s.clip_fraction),
            mean_state_norm: a.actor.mean_state_norm(),
            skipped_updates: skipped_ep,
            wall_s,
            cpu_s,
        };
        csv.write(&row).map_err(io(&csv_path))?;
        let ma = log::tail_mean(&a.returns, 20);
        let rate = (a.episode - start_ep) as f64 / wall_start.elapsed().as_secs_f64().max(1e-9);
        progress.episode(i, a.episode, ma, rate);
        if a.episode % cfg.checkpoint_every == 0 || a.episode == cfg.episodes {
            checkpoint::save(&ckpt, &a.snapshot(cfg, cpu_s, wall_s))?;
        }
    }
    progress.finish(i);
    let (cpu_s, wall_s) = elapsed(&a);
    Ok(AgentSummary {
        agent: i,
        seed: a.seed,
        final_ma20: log::tail_mean(&a.returns, 20),
        first_ma_195: log::first_ma_195(&a.returns),
        cpu_s,
        wall_s,
        skipped_updates: a.skipped,
        kept: match cfg.filter {
            Filter::None => true,
            Filter::Paper => log::paper_filter_keeps(&a.returns),
        },
    })
}

/// The first of `runs/<label>`, `runs/<label>-2`, ... that holds no run yet.
pub fn fresh_run_dir(label: &str) -> PathBuf {
    let base = Path::new("runs");
    (1..)
        .map(|i| match i {
            1 => base.join(label),
            _ => base.join(format!("{label}-{i}")),
        })
        .find(|d| !d.join("config.toml").exists())
        .unwrap_or_else(|| base.join(label))
}

/// Start a fresh run of `cfg` in `run` (config.toml, agent dirs, summary.json).
pub fn train(
    cfg: &Config,
    run: &Path,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<Summary, TrainError> {
    cfg.validate().map_err(TrainError::Config)?;
    // Fail early (before creating files) if the policy cannot be built.
    let env = build_env(cfg, 0)?;
    build_policy(
        cfg,
        env.obs_dim(),
        env.num_actions(),
        &mut ChaCha8Rng::seed_from_u64(0),
    )?;
    if run.join("config.toml").exists() {
        // Never overwrite an earlier run's results.
        return Err(TrainError::Resume(format!(
            "{}: already holds a training run; continue it with `--resume {}` or choose another --out",
            run.display(),
            run.display()
        )));
    }
    std::fs::create_dir_all(run).map_err(io(run))?;
    let toml = cfg.to_toml().map_err(TrainError::Config)?;
    let cpath = run.join("config.toml");
    std::fs::write(&cpath, toml).map_err(io(&cpath))?;
    if cfg.policy == "circuit" {
        // The run keeps the exact circuit it trained (the embedded default included).
        let dst = run.join("circuit.cv");
        std::fs::write(&dst, circuit_source(cfg)?).map_err(io(&dst))?;
    }
    run_all(cfg, run, false, opts, progress)
}

/// Load `run/config.toml` (the resolved config of an earlier run).
pub fn load_run_config(run: &Path) -> Result<Config, TrainError> {
    Config::from_toml_file(&run.join("config.toml")).map_err(TrainError::Resume)
}

/// Continue the run in `run` to `cfg.episodes`. `cfg` must equal the stored config except for
/// `episodes` (which may grow).
pub fn resume(
    cfg: &Config,
    run: &Path,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<Summary, TrainError> {
    cfg.validate().map_err(TrainError::Config)?;
    let stored = load_run_config(run)?;
    let mut a = stored.clone();
    a.episodes = cfg.episodes;
    a.filter = cfg.filter;
    if &a != cfg {
        return Err(TrainError::Resume(format!(
            "{}: only --episodes and --filter may change on resume",
            run.join("config.toml").display()
        )));
    }
    // Refuse to shrink before touching anything in the run directory.
    for i in 0..cfg.agents {
        let ckpt = agent_dir(run, i).join("checkpoint.json");
        if ckpt.exists() {
            let done = checkpoint::load(&ckpt)?.episode;
            if done > cfg.episodes {
                return Err(TrainError::Resume(format!(
                    "{}: already has {done} episodes, more than the {} requested",
                    ckpt.display(),
                    cfg.episodes
                )));
            }
        }
    }
    let cpath = run.join("config.toml");
    std::fs::write(&cpath, cfg.to_toml().map_err(TrainError::Config)?).map_err(io(&cpath))?;
    run_all(cfg, run, true, opts, progress)
}

fn run_all(
    cfg: &Config,
    run: &Path,
    resume: bool,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<Summary, TrainError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .build()
        .map_err(|e| TrainError::Config(format!("thread pool: {e}")))?;
    let results: Vec<Result<AgentSummary, TrainError>> = pool.install(|| {
        (0..cfg.agents)
            .into_par_iter()
            .map(|i| run_agent(cfg, run, i, resume, opts, progress))
            .collect()
    });
    let agents_summary = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let summary = Summary {
        label: cfg.label.clone(),
        policy: cfg.policy.clone(),
        agents: cfg.agents,
        episodes: cfg.episodes,
        seed: cfg.seed,
        filter: cfg.filter,
        agents_summary,
    };
    let spath = run.join("summary.json");
    let text =
        serde_json::to_string_pretty(&summary).map_err(|e| TrainError::Config(e.to_string()))?;
    std::fs::write(&spath, text).map_err(io(&spath))?;
    Ok(summary)
}

/// Result of `cvc eval`.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalResult {
    pub returns: Vec<f64>,
}

/// Replay the policy of a checkpoint for `episodes` episodes on fresh resets seeded by `seed`;
/// `greedy` takes the most probable action, otherwise samples.
pub fn eval(
    ckpt: &Path,
    episodes: usize,
    greedy: bool,
    seed: u64,
) -> Result<EvalResult, TrainError> {
    let st = checkpoint::load(ckpt)?;
    let cfg = st.config.clone();
    let mut env = build_env(&cfg, seed)?;
    let (od, na) = (env.obs_dim(), env.num_actions());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut actor = build_policy(&cfg, od, na, &mut rng)?;
    if st.actor_params.len() != actor.num_params() {
        return Err(TrainError::Resume(format!(
            "{}: parameter count does not match its policy",
            ckpt.display()
        )));
    }
    actor.set_params(&st.actor_params);
    let mut obs = vec![0.0; od];
    let mut z = vec![0.0; na];
    let mut probs = vec![0.0; na];
    let mut returns = Vec::with_capacity(episodes);
    for _ in 0..episodes {
        env.reset(&mut obs);
        let mut ret = 0.0;
        loop {
            actor.logits(&obs, &mut z);
            softmax(&z, &mut probs);
            let act = if greedy {
                argmax(&probs)
            } else {
                sample_categorical(&probs, u64_to_unit(rng.next_u64()))
            };
            let s = env.step(act, &mut obs);
            ret += s.reward;
            if s.terminated || s.truncated {
                break;
            }
        }
        returns.push(ret);
    }
    Ok(EvalResult { returns })
}
