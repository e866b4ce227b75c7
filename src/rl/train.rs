//! Run orchestration: per-agent training loops (rayon, one task per agent, so results never
//! depend on --jobs; each agent steps its environment copies in lockstep rounds), checkpoints
//! and resume, progress reporting. The run directory is `run_dir.rs`, `cvc eval` is `eval.rs`.

use super::actor::{build_actor, circuit_source};
use super::adam::Adam;
use super::checkpoint::{self, AgentState, ChaChaState};
use super::config::{Config, Filter};
use super::dist::ActionDist;
use super::error::io;
pub use super::error::TrainError;
pub use super::eval::{eval, EvalResult};
use super::log::{self, AgentSummary, CsvLog, EpisodeRow, Summary};
use super::mlp::Mlp;
use super::policy::{non_finite_output, PolicyModel};
use super::ppo::{Algorithm, Buffer, CriticInput, Models, Ppo, UpdateStats};
pub use super::run_dir::{
    agent_dir, circuit_hash, fresh_run_dir, load_run_config, lock_run, RunLock,
};
use super::run_dir::{check_circuit_hash, run_circuit, RunCircuit};
use super::seed::agent_seed;
use super::vec_env::VecEnv;
use crate::ir::params::named_params;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// Receives per-agent progress; must be cheap (called once per episode).
pub trait Progress: Sync {
    fn start(&self, _agent: usize, _done: usize, _total: usize) {}
    fn episode(&self, _agent: usize, _episode: usize, _ma20: f64, _eps_per_s: f64) {}
    fn finish(&self, _agent: usize) {}
    /// Polled before every round of episodes: `true` asks every agent to checkpoint where it
    /// is and stop (the run then ends with `TrainError::Interrupted` and `resume` continues
    /// it exactly).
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
    /// Test hook simulating a kill: stop every agent when it has completed this many episodes
    /// (at the start of a round), without the final checkpoint or summary (returns
    /// `TrainError::Interrupted`).
    pub interrupt_after: Option<usize>,
    /// Refuse settings whose per-agent transition buffers, summed over the agents training at
    /// once, would exceed this many bytes (`--max-bytes`; 0 = the default, 1 GiB).
    pub max_bytes: usize,
}

/// The default of [`RunOptions::max_bytes`] (the same as `cvc check` / `cvc run`'s).
pub const DEFAULT_MAX_BYTES: usize = 1 << 30;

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
    dist: Box<dyn ActionDist>,
    algo: Box<dyn Algorithm>,
    critic: Mlp,
    /// What the critic sees of an observation (`critic_input`).
    critic_input: CriticInput,
    /// Optimises `[actor params, dist params]` together.
    actor_opt: Adam,
    critic_opt: Adam,
    rng: ChaCha8Rng,
    envs: VecEnv,
    buffer: Buffer,
    returns: Vec<f64>,
    skipped: u64,
    cpu0: f64,
    wall0: f64,
}

/// Transitions held before an update: `update_every`, or one round of episodes (`horizon`
/// steps of every copy); both bounded by memory_size (an update is forced when the buffer
/// reaches it).
fn buffer_capacity(cfg: &Config, horizon: Option<usize>) -> usize {
    let horizon = horizon.unwrap_or(cfg.memory_size);
    if cfg.update_every > 0 {
        cfg.update_every
    } else {
        horizon.saturating_mul(cfg.num_envs).min(cfg.memory_size)
    }
}

/// Refuses settings whose transition buffers (per agent: observation, next observation,
/// action and distribution record as f64, reward f64, two flags, a u32 stream id) summed over
/// the agents that train at once exceed `opts.max_bytes`, before anything is allocated.
fn check_memory(
    cfg: &Config,
    envs: &VecEnv,
    action_len: usize,
    record_len: usize,
    opts: &RunOptions,
) -> Result<(), TrainError> {
    let limit = if opts.max_bytes == 0 {
        DEFAULT_MAX_BYTES
    } else {
        opts.max_bytes
    } as u128;
    let cap = buffer_capacity(cfg, envs.spec().max_episode_steps) as u128;
    let per_transition = (2 * envs.obs_dim() + action_len + record_len + 1) as u128 * 8 + 6;
    let threads = match opts.jobs {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        j => j,
    };
    let live = cfg.agents.min(threads) as u128;
    let bytes = cap * per_transition * live;
    if bytes > limit {
        return Err(TrainError::Memory(format!(
            "the transition buffers would take {bytes} bytes ({cap} transitions of \
             {per_transition} bytes x {live} agents training at once; set by horizon, \
             memory_size, update_every and num_envs), over the limit of {limit} bytes; lower \
             those settings or raise the limit with --max-bytes"
        )));
    }
    Ok(())
}

/// The learning algorithm `cfg` names (PPO, the only one so far).
fn build_algorithm(cfg: &Config) -> Box<dyn Algorithm> {
    Box::new(Ppo::new(cfg.ppo()))
}

impl Agent {
    fn fresh(cfg: &Config, agent: usize) -> Result<Self, TrainError> {
        let seed = agent_seed(cfg.seed, cfg.first_agent + agent);
        let envs = VecEnv::new(cfg, seed, cfg.num_envs)?;
        let od = envs.obs_dim();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (actor, dist) = build_actor(cfg, envs.spec(), envs.view(), &mut rng)?;
        let critic = Mlp::glorot(od, cfg.critic_hidden, 1, &mut rng);
        let critic_input = if cfg.critic_input == "bounds" {
            let (low, high) = envs.view_bounds();
            CriticInput::from_bounds(&low, &high)
        } else {
            CriticInput::default()
        };
        let actor_opt = Adam::new(
            actor.num_params() + dist.params().len(),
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
        let cap = buffer_capacity(cfg, envs.spec().max_episode_steps);
        let buffer = Buffer::new(od, dist.action_len(), dist.record_len(), cap);
        Ok(Agent {
            state_agent: agent,
            seed,
            episode: 0,
            actor,
            dist,
            algo: build_algorithm(cfg),
            critic,
            critic_input,
            actor_opt,
            critic_opt,
            rng,
            envs,
            buffer,
            // Grows with the episodes actually played; the reserve is only a hint.
            returns: Vec::with_capacity(cfg.episodes.min(1 << 16)),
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
        let n_actor = st.actor_params.len() + st.dist_params.len();
        if st.actor_params.len() != a.actor.num_params()
            || st.dist_params.len() != a.dist.params().len()
            || st.critic_params.len() != a.critic.params().len()
            || st.actor_opt.m.len() != n_actor
            || st.actor_opt.v.len() != n_actor
            || st.critic_opt.m.len() != st.critic_params.len()
            || st.critic_opt.v.len() != st.critic_params.len()
        {
            return Err(bad(
                "parameter counts do not match the configured policy".into()
            ));
        }
        if !st.env_id.is_empty() && st.env_id != a.envs.spec().id {
            return Err(bad(format!(
                "trained on {}, the run is configured for {}",
                st.env_id,
                a.envs.spec().id
            )));
        }
        let b = &st.buffer;
        let od = a.envs.obs_dim();
        let (al, rl) = (a.dist.action_len(), a.dist.record_len());
        let n = b.len();
        let buffer_ok = (n == 0 || (b.obs_dim == od && b.action_len == al && b.record_len == rl))
            && b.is_consistent()
            && (0..n).all(|t| a.dist.valid_action(b.action_at(t)))
            && b.streams.iter().all(|&s| (s as usize) < a.envs.len());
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
        if st.other_env_rngs.len() + 1 != a.envs.len() {
            return Err(bad(format!(
                "holds {} environment copies, the run has {}",
                st.other_env_rngs.len() + 1,
                a.envs.len()
            )));
        }
        a.actor.set_params(&st.actor_params);
        a.dist.set_params(&st.dist_params);
        a.critic.set_params(&st.critic_params);
        a.actor_opt = st.actor_opt;
        a.critic_opt = st.critic_opt;
        a.rng = chacha_restore(&st.rng).map_err(bad)?;
        if let Some(r) = &st.shot_rng {
            a.actor.set_shot_rng(chacha_restore(r).map_err(bad)?);
        }
        a.envs.set_rng_words(0, &st.env_rng).map_err(bad)?;
        for (j, w) in st.other_env_rngs.iter().enumerate() {
            a.envs.set_rng_words(j + 1, w).map_err(bad)?;
        }
        a.buffer = st.buffer;
        a.buffer.obs_dim = od;
        a.buffer.action_len = al;
        a.buffer.record_len = rl;
        a.episode = st.episode;
        a.returns = st.returns;
        a.skipped = st.skipped_updates;
        a.cpu0 = st.cpu_s;
        a.wall0 = st.wall_s;
        Ok(a)
    }

    fn snapshot(&self, cfg: &Config, rc: &RunCircuit, cpu_s: f64, wall_s: f64) -> AgentState {
        let mut env_rngs = self.envs.rng_words();
        let rest = env_rngs.split_off(1.min(env_rngs.len()));
        AgentState {
            config: cfg.clone(),
            env_id: self.envs.spec().id.clone(),
            agent: self.state_agent,
            seed: self.seed,
            episode: self.episode,
            actor_params: self.actor.params().to_vec(),
            dist_params: self.dist.params().to_vec(),
            critic_params: self.critic.params().to_vec(),
            actor_opt: self.actor_opt.clone(),
            critic_opt: self.critic_opt.clone(),
            rng: chacha_state(&self.rng),
            env_rng: env_rngs.pop().unwrap_or_default(),
            other_env_rngs: rest,
            buffer: self.buffer.clone(),
            returns: self.returns.clone(),
            skipped_updates: self.skipped,
            cpu_s,
            wall_s,
            circuit_hash: rc.hash.clone(),
            params: rc
                .program
                .as_ref()
                .and_then(|p| named_params(p, self.actor.params()))
                .unwrap_or_default(),
            shot_rng: self.actor.shot_rng().map(chacha_state),
        }
    }

    /// One update of the algorithm on the buffer, which is then cleared.
    /// The first parameter (actor, action distribution, critic) an update left non-finite,
    /// named by its model and flat index; `None` when all are finite.
    fn non_finite_parameter(&self) -> Option<String> {
        let models: [(&str, &[f64]); 3] = [
            ("actor", self.actor.params()),
            ("action distribution", self.dist.params()),
            ("critic", self.critic.params()),
        ];
        models.iter().find_map(|(model, p)| {
            let k = p.iter().position(|x| !x.is_finite())?;
            Some(format!(
                "the update made {model} parameter {k} {}; lower the learning rate",
                p[k]
            ))
        })
    }

    fn update(&mut self) -> UpdateStats {
        let s = self.algo.update(
            Models {
                actor: self.actor.as_mut(),
                dist: self.dist.as_mut(),
                critic: &mut self.critic,
                critic_input: &self.critic_input,
                actor_opt: &mut self.actor_opt,
                critic_opt: &mut self.critic_opt,
            },
            &self.buffer,
            &mut self.rng,
        );
        self.buffer.clear();
        s
    }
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

/// Buffers of one agent's rounds, sized once (the rollout allocates nothing per step).
struct RoundScratch {
    /// Per copy: the actor's view of its current and next observation.
    obs: Vec<f64>,
    next: Vec<f64>,
    /// The live copies' observations, packed for one batched policy call, and its outputs.
    batch_obs: Vec<f64>,
    batch_out: Vec<f64>,
    live: Vec<usize>,
    action: Vec<f64>,
    record: Vec<f64>,
    rets: Vec<f64>,
    lens: Vec<usize>,
    running: Vec<bool>,
}

impl RoundScratch {
    fn new(a: &Agent) -> Self {
        let (n, od, zl) = (a.envs.len(), a.envs.obs_dim(), a.dist.input_len());
        RoundScratch {
            obs: vec![0.0; n * od],
            next: vec![0.0; n * od],
            batch_obs: vec![0.0; n * od],
            batch_out: vec![0.0; n * zl],
            live: Vec::with_capacity(n),
            action: vec![0.0; a.dist.action_len()],
            record: vec![0.0; a.dist.record_len()],
            rets: vec![0.0; n],
            lens: vec![0; n],
            running: vec![false; n],
        }
    }
}

/// What one round of episodes produced.
struct Round {
    /// Episodes in the round (copies 0..m).
    m: usize,
    stats: Option<(UpdateStats, usize)>,
    skipped: u64,
}

/// One round: copies `0..m` each play one episode, stepped in lockstep, the policy evaluated
/// on the batch of the copies still running; updates happen when the buffer holds
/// `update_every` transitions, or (`update_every = 0`) when the round ends, and always when it
/// reaches `memory_size`. With one copy a round is one episode.
fn play_round(
    a: &mut Agent,
    cfg: &Config,
    m: usize,
    i: usize,
    sc: &mut RoundScratch,
) -> Result<Round, TrainError> {
    let (od, zl) = (a.envs.obs_dim(), a.dist.input_len());
    let limit = if cfg.update_every > 0 {
        cfg.update_every
    } else {
        cfg.memory_size
    };
    let episode = a.episode;
    let env_err = |error| TrainError::EnvStep {
        agent: i,
        episode: episode + 1,
        error,
    };
    for j in 0..m {
        a.envs
            .reset(j, &mut sc.obs[j * od..(j + 1) * od])
            .map_err(env_err)?;
        sc.rets[j] = 0.0;
        sc.lens[j] = 0;
        sc.running[j] = true;
    }
    let mut round = Round {
        m,
        stats: None,
        skipped: 0,
    };
    let mut running = m;
    while running > 0 {
        sc.live.clear();
        sc.live.extend((0..m).filter(|&j| sc.running[j]));
        for (r, &j) in sc.live.iter().enumerate() {
            sc.batch_obs[r * od..(r + 1) * od].copy_from_slice(&sc.obs[j * od..(j + 1) * od]);
        }
        let b = sc.live.len();
        a.actor
            .logits_batch(&sc.batch_obs[..b * od], &mut sc.batch_out[..b * zl]);
        let outputs = &sc.batch_out[..b * zl];
        if let Some((r, why)) = non_finite_output(&*a.actor, outputs, zl, &sc.batch_obs, od) {
            return Err(TrainError::PolicyFault {
                agent: i,
                episode: episode + 1 + sc.live[r],
                why,
            });
        }
        for r in 0..b {
            let j = sc.live[r];
            a.dist.set_input(&sc.batch_out[r * zl..(r + 1) * zl]);
            a.dist.record(&mut sc.record);
            a.dist.sample(&mut a.rng, &mut sc.action);
            let next = &mut sc.next[j * od..(j + 1) * od];
            let st = a.envs.step(j, &sc.action, next).map_err(env_err)?;
            let done = st.terminated || st.truncated;
            a.buffer.push(
                j as u32,
                &sc.obs[j * od..(j + 1) * od],
                &sc.action,
                &sc.record,
                st.reward,
                next,
                st.terminated,
                done,
            );
            sc.rets[j] += st.reward;
            sc.lens[j] += 1;
            if done {
                sc.running[j] = false;
                running -= 1;
            }
            let round_end = cfg.update_every == 0 && running == 0;
            if a.buffer.len() >= limit || round_end {
                let s = a.update();
                round.skipped += s.skipped as u64;
                merge_stats(&mut round.stats, &s);
                if let Some(why) = a.non_finite_parameter() {
                    return Err(TrainError::PolicyFault {
                        agent: i,
                        episode: episode + 1 + j,
                        why,
                    });
                }
            }
            sc.obs[j * od..(j + 1) * od].copy_from_slice(&sc.next[j * od..(j + 1) * od]);
        }
    }
    Ok(round)
}

/// Train one agent to `cfg.episodes`, starting fresh or from its checkpoint.
fn run_agent(
    cfg: &Config,
    rc: &RunCircuit,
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
        check_circuit_hash(&st, rc, &ckpt)?;
        let csv = CsvLog::resume(&csv_path, &st.returns).map_err(io(&csv_path))?;
        (Agent::from_state(&rc.built, st, &ckpt)?, csv)
    } else {
        (
            Agent::fresh(&rc.built, i)?,
            CsvLog::create(&csv_path).map_err(io(&csv_path))?,
        )
    };
    let mut sc = RoundScratch::new(&a);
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
            checkpoint::save(&ckpt, &a.snapshot(cfg, rc, cpu_s, wall_s))?;
            return Err(TrainError::Interrupted(a.episode));
        }
        let m = a.envs.len().min(cfg.episodes - a.episode);
        let round = play_round(&mut a, cfg, m, i, &mut sc)?;
        let before = a.episode;
        let (cpu_s, wall_s) = elapsed(&a);
        let stats = round.stats;
        let mean = |f: fn(&UpdateStats) -> f64| stats.map(|(s, n)| f(&s) / n as f64);
        let norm = a.actor.mean_state_norm();
        for j in 0..round.m {
            a.episode += 1;
            a.returns.push(sc.rets[j]);
            let row = EpisodeRow {
                episode: a.episode,
                ret: sc.rets[j],
                length: sc.lens[j],
                policy_loss: mean(|s| s.policy_loss),
                value_loss: mean(|s| s.value_loss),
                entropy: mean(|s| s.entropy),
                approx_kl: mean(|s| s.approx_kl),
                clip_fraction: mean(|s| s.clip_fraction),
                mean_state_norm: norm,
                // The round's skipped minibatches, counted once (on its last episode).
                skipped_updates: if j + 1 == round.m { round.skipped } else { 0 },
                wall_s,
                cpu_s,
            };
            csv.write(&row).map_err(io(&csv_path))?;
        }
        a.skipped += round.skipped;
        let ma = log::tail_mean(&a.returns, 20);
        let rate = (a.episode - start_ep) as f64 / wall_start.elapsed().as_secs_f64().max(1e-9);
        progress.episode(i, a.episode, ma, rate);
        let k = cfg.checkpoint_every;
        if a.episode / k > before / k || a.episode == cfg.episodes {
            checkpoint::save(&ckpt, &a.snapshot(cfg, rc, cpu_s, wall_s))?;
        }
    }
    progress.finish(i);
    let (cpu_s, wall_s) = elapsed(&a);
    let threshold = a.envs.spec().reward_threshold;
    Ok(AgentSummary {
        agent: i,
        seed: a.seed,
        final_ma20: log::tail_mean(&a.returns, 20),
        first_ma_threshold: threshold.and_then(|t| log::first_ma_at_least(&a.returns, t)),
        cpu_s,
        wall_s,
        skipped_updates: a.skipped,
        kept: match cfg.filter {
            Filter::None => true,
            Filter::Paper => log::paper_filter_keeps(&a.returns),
        },
    })
}

/// Builds one environment and actor (where the circuit/environment contract is checked) and
/// estimates the buffers' memory, so bad settings fail before any file is created.
fn preflight(cfg: &Config, opts: &RunOptions) -> Result<(), TrainError> {
    let envs = VecEnv::new(cfg, 0, 1)?;
    let (_, dist) = build_actor(
        cfg,
        envs.spec(),
        envs.view(),
        &mut ChaCha8Rng::seed_from_u64(0),
    )?;
    check_memory(cfg, &envs, dist.action_len(), dist.record_len(), opts)
}

/// Start a fresh run of `cfg` in `run` (config.toml, agent dirs, summary.json).
pub fn train(
    cfg: &Config,
    run: &Path,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<Summary, TrainError> {
    cfg.validate().map_err(TrainError::Config)?;
    preflight(cfg, opts)?;
    let already = || {
        // Never overwrite an earlier run's results.
        TrainError::Resume(format!(
            "{}: already holds a training run; continue it with `--resume {}` or choose another --out",
            run.display(),
            run.display()
        ))
    };
    if run.join("config.toml").exists() {
        return Err(already());
    }
    let toml = cfg.to_toml().map_err(TrainError::Config)?;
    std::fs::create_dir_all(run).map_err(io(run))?;
    let _lock = lock_run(run)?;
    // `create_new` makes taking the directory atomic: of two trainings racing for it, one
    // creates config.toml and the other is refused.
    let cpath = run.join("config.toml");
    let mut file = match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&cpath)
    {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Err(already()),
        Err(e) => return Err(io(&cpath)(e)),
    };
    {
        use std::io::Write;
        file.write_all(toml.as_bytes()).map_err(io(&cpath))?;
        file.sync_all().map_err(io(&cpath))?;
    }
    if cfg.policy == "circuit" {
        // The run keeps the exact circuit it trained (the embedded default included), and
        // trains (and later resumes and evaluates) from that copy.
        let dst = run.join("circuit.cv");
        std::fs::write(&dst, circuit_source(cfg)?).map_err(io(&dst))?;
    }
    let rc = run_circuit(cfg, Some(run))?;
    run_all(cfg, &rc, run, false, opts, progress)
}

/// Continue the run in `run` to `cfg.episodes`. `cfg` must equal the stored config except for
/// `episodes` (which may grow) and `filter`.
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
    let _lock = lock_run(run)?;
    let rc = run_circuit(cfg, Some(run))?;
    // Refuse to shrink, or to continue on another circuit, before touching anything in the
    // run directory.
    for i in 0..cfg.agents {
        let ckpt = agent_dir(run, i).join("checkpoint.json");
        if ckpt.exists() {
            let st = checkpoint::load(&ckpt)?;
            check_circuit_hash(&st, &rc, &ckpt)?;
            let done = st.episode;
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
    run_all(cfg, &rc, run, true, opts, progress)
}

fn run_all(
    cfg: &Config,
    rc: &RunCircuit,
    run: &Path,
    resume: bool,
    opts: &RunOptions,
    progress: &dyn Progress,
) -> Result<Summary, TrainError> {
    let spec = VecEnv::new(cfg, 0, 1)?.spec().clone();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .build()
        .map_err(|e| TrainError::Config(format!("thread pool: {e}")))?;
    let results: Vec<Result<AgentSummary, TrainError>> = pool.install(|| {
        (0..cfg.agents)
            .into_par_iter()
            .map(|i| run_agent(cfg, rc, run, i, resume, opts, progress))
            .collect()
    });
    let agents_summary = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let summary = Summary {
        label: cfg.label.clone(),
        policy: cfg.policy.clone(),
        env: spec.id.clone(),
        reward_threshold: spec.reward_threshold,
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
