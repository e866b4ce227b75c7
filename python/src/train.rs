//! The trainer from Python: `cvc train` / `--resume` on a config given as JSON, progress events
//! delivered to a Python callback on the calling thread, Ctrl-C turned into a clean stop (every
//! agent checkpoints and the run resumes exactly); and the policy of a checkpoint.

use crate::arrays::{flat, owned};
use crate::{CircuitError, TrainError};
use cvc::rl::actor::build_actor;
use cvc::rl::config::Config;
use cvc::rl::dist::ActionDist;
use cvc::rl::env::Space;
use cvc::rl::policy::PolicyModel;
use cvc::rl::train::{self as trainer, Progress};
use cvc::rl::vec_env::VecEnv;
use numpy::{PyArrayDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::sync::Mutex;
use std::time::Duration;

/// How often the waiting thread looks for Ctrl-C (and delivers queued progress).
const POLL: Duration = Duration::from_millis(50);

fn train_err(e: impl std::fmt::Display) -> PyErr {
    TrainError::new_err(e.to_string())
}

fn config_json(cfg: &Config) -> PyResult<String> {
    serde_json::to_string(cfg).map_err(train_err)
}

/// The default configuration (no file), or the one a TOML file resolves to, as JSON.
#[pyfunction]
#[pyo3(signature = (path=None))]
pub fn default_config(path: Option<PathBuf>) -> PyResult<String> {
    let cfg = match path {
        Some(p) => Config::from_toml_file(&p).map_err(train_err)?,
        None => Config::default(),
    };
    config_json(&cfg)
}

/// The label `cvc train` gives a run on `env` when neither a flag nor the config names one
/// (`cartpole` on CartPole, else the id in lower case: `pendulum-v1`).
#[pyfunction]
pub fn default_label(env: &str) -> String {
    cvc::rl::config::default_label(env)
}

/// The stored configuration of the run in `run` (its `config.toml`), as JSON.
#[pyfunction]
pub fn run_config(run: PathBuf) -> PyResult<String> {
    config_json(&trainer::load_run_config(&run).map_err(train_err)?)
}

/// One progress report from an agent's thread.
enum Event {
    Start(usize, usize, usize),
    Episode(usize, usize, f64, f64),
    Finish(usize),
}

/// Queues the trainer's progress for the calling thread and carries its stop request.
struct Relay {
    tx: Mutex<Sender<Event>>,
    stop: AtomicBool,
}

impl Relay {
    fn send(&self, e: Event) {
        if let Ok(tx) = self.tx.lock() {
            // The receiver outlives the run; a send cannot fail before it ends.
            let _ = tx.send(e);
        }
    }
}

impl Progress for Relay {
    fn start(&self, agent: usize, done: usize, total: usize) {
        self.send(Event::Start(agent, done, total));
    }
    fn episode(&self, agent: usize, episode: usize, ma20: f64, eps_per_s: f64) {
        self.send(Event::Episode(agent, episode, ma20, eps_per_s));
    }
    fn finish(&self, agent: usize) {
        self.send(Event::Finish(agent));
    }
    fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// Delivers one event as `progress(kind, agent, episode, total, ma20, eps_per_s)`.
fn deliver(py: Python<'_>, progress: &Bound<'_, PyAny>, e: Event, total: usize) -> PyResult<()> {
    let nan = f64::NAN;
    let args = match e {
        Event::Start(a, done, t) => ("start", a, done, t, nan, nan),
        Event::Episode(a, ep, ma, rate) => ("episode", a, ep, total, ma, rate),
        Event::Finish(a) => ("finish", a, total, total, nan, nan),
    };
    let _ = py;
    progress.call1(args).map(|_| ())
}

/// Runs `cvc train` (or, with `resume`, `cvc train --resume RUN`) on the config `config`
/// (JSON of every config key), in run directory `run`. The trainer works on its own threads
/// without the GIL; this thread delivers progress to `progress` and polls for signals. A
/// KeyboardInterrupt (or an exception from `progress`) asks every agent to checkpoint and
/// stop; the exception is then raised with the run left resumable. Returns `summary.json`.
#[pyfunction]
#[pyo3(signature = (config, run, resume=false, jobs=0, progress=None, interrupt_after=None))]
pub fn train(
    py: Python<'_>,
    config: &str,
    run: PathBuf,
    resume: bool,
    jobs: usize,
    progress: Option<Bound<'_, PyAny>>,
    interrupt_after: Option<usize>,
) -> PyResult<String> {
    let cfg: Config = serde_json::from_str(config)
        .map_err(|e| TrainError::new_err(format!("invalid configuration: {e}")))?;
    let opts = trainer::RunOptions {
        jobs,
        interrupt_after,
        max_bytes: trainer::DEFAULT_MAX_BYTES,
    };
    let (tx, rx) = channel();
    // Borrowed by the GIL-free wait below, which needs a `Sync` handle.
    let rx = Mutex::new(rx);
    let relay = Relay {
        tx: Mutex::new(tx),
        stop: AtomicBool::new(false),
    };
    let total = cfg.episodes;
    let mut raised: Option<PyErr> = None;
    let result = std::thread::scope(|s| {
        let (cfg, run, opts, relay) = (&cfg, run.as_path(), &opts, &relay);
        let worker = s.spawn(move || {
            if resume {
                trainer::resume(cfg, run, opts, relay)
            } else {
                trainer::train(cfg, run, opts, relay)
            }
        });
        loop {
            let got = py.detach(|| match rx.lock() {
                Ok(r) => r.recv_timeout(POLL),
                Err(_) => Err(RecvTimeoutError::Disconnected),
            });
            match got {
                Ok(e) => {
                    if let (Some(p), None) = (&progress, &raised) {
                        if let Err(err) = deliver(py, p, e, total) {
                            relay.stop.store(true, Ordering::Relaxed);
                            raised = Some(err);
                        }
                    }
                }
                Err(RecvTimeoutError::Timeout) if worker.is_finished() => break,
                Err(_) => {}
            }
            if raised.is_none() {
                if let Err(err) = py.check_signals() {
                    relay.stop.store(true, Ordering::Relaxed);
                    raised = Some(err);
                }
            }
        }
        worker.join()
    });
    if let Some(err) = raised {
        return Err(err);
    }
    let summary = match result {
        Ok(r) => r.map_err(train_err)?,
        Err(_) => return Err(TrainError::new_err("the trainer panicked")),
    };
    serde_json::to_string(&summary).map_err(train_err)
}

/// The actor of a checkpoint with its action distribution, rebuilt as `cvc eval` rebuilds it.
#[pyclass(module = "cvc._cvc", frozen)]
pub struct NativePolicy {
    inner: Mutex<Actor>,
    config: String,
    episode: usize,
    obs_dim: usize,
    output_len: usize,
    action_len: usize,
    discrete: bool,
    path: PathBuf,
}

/// The policy model, its distribution head and the generator actions are sampled with.
struct Actor {
    model: Box<dyn PolicyModel>,
    dist: Box<dyn ActionDist>,
    rng: ChaCha8Rng,
}

#[pymethods]
impl NativePolicy {
    /// Loads `checkpoint`; `seed` seeds the action sampling exactly as `cvc eval --seed`.
    #[new]
    #[pyo3(signature = (checkpoint, seed=12345))]
    fn new(py: Python<'_>, checkpoint: PathBuf, seed: u64) -> PyResult<Self> {
        let built = py.detach(|| -> Result<_, String> {
            let st = cvc::rl::checkpoint::load(&checkpoint).map_err(|e| e.to_string())?;
            let mut cfg = st.config.clone();
            cfg.normalize();
            let envs = VecEnv::new(&cfg, seed, 1).map_err(|e| e.to_string())?;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (mut model, mut dist) =
                build_actor(&cfg, envs.spec(), envs.view(), &mut rng).map_err(|e| e.to_string())?;
            if st.actor_params.len() != model.num_params()
                || st.dist_params.len() != dist.params().len()
            {
                return Err(format!(
                    "{}: parameter count does not match its policy",
                    checkpoint.display()
                ));
            }
            model.set_params(&st.actor_params);
            dist.set_params(&st.dist_params);
            let discrete = matches!(envs.spec().action, Space::Discrete(_));
            Ok((
                Actor { model, dist, rng },
                cfg,
                st.episode,
                envs.obs_dim(),
                discrete,
            ))
        });
        let (actor, cfg, episode, obs_dim, discrete) = built.map_err(TrainError::new_err)?;
        Ok(NativePolicy {
            output_len: actor.dist.input_len(),
            action_len: actor.dist.action_len(),
            inner: Mutex::new(actor),
            config: config_json(&cfg)?,
            episode,
            obs_dim,
            discrete,
            path: checkpoint,
        })
    }

    /// The run's configuration (JSON).
    #[getter]
    fn config(&self) -> String {
        self.config.clone()
    }
    /// Episodes the agent had completed when the checkpoint was written.
    #[getter]
    fn episode(&self) -> usize {
        self.episode
    }
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Policy outputs per state (logits, or a Gaussian's means).
    #[getter]
    fn output_len(&self) -> usize {
        self.output_len
    }
    /// Numbers per action (1 for a discrete action's index).
    #[getter]
    fn action_len(&self) -> usize {
        self.action_len
    }
    /// The action space is Discrete.
    #[getter]
    fn discrete(&self) -> bool {
        self.discrete
    }
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// Policy outputs `(B, output_len)` for observations `(B, obs_dim)`.
    fn logits<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let b = self.rows(&obs)?;
        let (od, no) = (self.obs_dim, self.output_len);
        let x = flat(&obs);
        let x = &*x;
        let z = py.detach(|| {
            let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
            let mut z = vec![0.0; b * no];
            for k in 0..b {
                g.model
                    .logits(&x[k * od..(k + 1) * od], &mut z[k * no..(k + 1) * no]);
            }
            z
        });
        owned(py, z, &[b, no])
    }

    /// Actions `(B, action_len)`: the distribution's mode (`greedy`) or a sample drawn with
    /// the policy's generator, one per row in order (the draws `cvc eval` makes).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f64>,
        greedy: bool,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let b = self.rows(&obs)?;
        let (od, no, na) = (self.obs_dim, self.output_len, self.action_len);
        let x = flat(&obs);
        let x = &*x;
        let acts = py.detach(|| {
            let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
            let Actor { model, dist, rng } = &mut *g;
            let mut z = vec![0.0; no];
            let mut acts = vec![0.0; b * na];
            for k in 0..b {
                model.logits(&x[k * od..(k + 1) * od], &mut z);
                dist.set_input(&z);
                let a = &mut acts[k * na..(k + 1) * na];
                if greedy {
                    dist.mode(a);
                } else {
                    dist.sample(rng, a);
                }
            }
            acts
        });
        owned(py, acts, &[b, na])
    }
}

impl NativePolicy {
    fn rows(&self, obs: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<usize> {
        match obs.shape() {
            [b, n] if *n == self.obs_dim => Ok(*b),
            s => Err(CircuitError::new_err(format!(
                "observations: expected shape (batch, {}), got {s:?}",
                self.obs_dim
            ))),
        }
    }
}

/// `cvc eval`: returns of `episodes` episodes of the checkpoint's policy on resets seeded by
/// `seed` (greedy or sampled actions).
#[pyfunction]
#[pyo3(signature = (checkpoint, episodes=10, greedy=false, seed=12345))]
pub fn evaluate<'py>(
    py: Python<'py>,
    checkpoint: PathBuf,
    episodes: usize,
    greedy: bool,
    seed: u64,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let r = py
        .detach(|| trainer::eval(&checkpoint, episodes, greedy, seed))
        .map_err(train_err)?;
    let n = r.returns.len();
    owned(py, r.returns, &[n])
}
