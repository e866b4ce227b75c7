//! The trainer from Python: `cvc train` / `--resume` on a config given as JSON, progress events
//! delivered to a Python callback on the calling thread, Ctrl-C turned into a clean stop (every
//! agent checkpoints and the run resumes exactly); and the policy of a checkpoint.

use crate::arrays::{flat, owned};
use crate::{CircuitError, TrainError};
use cvc::rl::config::Config;
use cvc::rl::policy::{argmax, sample_categorical, softmax, PolicyModel};
use cvc::rl::seed::u64_to_unit;
use cvc::rl::train::{self as trainer, Progress};
use numpy::{PyArrayDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rand_chacha::rand_core::{Rng, SeedableRng};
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

/// The actor of a training checkpoint, rebuilt as `cvc eval` rebuilds it.
#[pyclass(module = "cvc._cvc", frozen)]
pub struct NativePolicy {
    inner: Mutex<(Box<dyn PolicyModel>, ChaCha8Rng)>,
    config: String,
    episode: usize,
    obs_dim: usize,
    num_actions: usize,
    path: PathBuf,
}

#[pymethods]
impl NativePolicy {
    /// Loads `checkpoint`; `seed` seeds the action sampling exactly as `cvc eval --seed`.
    #[new]
    #[pyo3(signature = (checkpoint, seed=12345))]
    fn new(py: Python<'_>, checkpoint: PathBuf, seed: u64) -> PyResult<Self> {
        let built = py.detach(|| -> Result<_, String> {
            let st = cvc::rl::checkpoint::load(&checkpoint).map_err(|e| e.to_string())?;
            let cfg = st.config.clone();
            let env = trainer::build_env(&cfg, seed).map_err(|e| e.to_string())?;
            let (od, na) = (env.obs_dim(), env.num_actions());
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut actor =
                trainer::build_policy(&cfg, od, na, &mut rng).map_err(|e| e.to_string())?;
            if st.actor_params.len() != actor.num_params() {
                return Err(format!(
                    "{}: parameter count does not match its policy",
                    checkpoint.display()
                ));
            }
            actor.set_params(&st.actor_params);
            Ok((actor, rng, cfg, st.episode, od, na))
        });
        let (actor, rng, cfg, episode, obs_dim, num_actions) =
            built.map_err(TrainError::new_err)?;
        Ok(NativePolicy {
            inner: Mutex::new((actor, rng)),
            config: config_json(&cfg)?,
            episode,
            obs_dim,
            num_actions,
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
    #[getter]
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// Logits `(B, A)` for observations `(B, obs_dim)`.
    fn logits<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (b, z) = self.map_obs(py, &obs, |_, z, _| z)?;
        owned(py, z, &[b, self.num_actions])
    }

    /// Actions `(B,)`: the most probable (`greedy`) or sampled from the softmax with the
    /// policy's generator, one draw per row (the draws `cvc eval` makes).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f64>,
        greedy: bool,
    ) -> PyResult<Bound<'py, PyArrayDyn<i64>>> {
        let na = self.num_actions;
        let (b, z) = self.map_obs(py, &obs, |rng, z, probs| {
            let mut acts = Vec::with_capacity(z.len() / na.max(1));
            for row in z.chunks_exact(na) {
                softmax(row, probs);
                let a = if greedy {
                    argmax(probs)
                } else {
                    sample_categorical(probs, u64_to_unit(rng.next_u64()))
                };
                acts.push(a as f64);
            }
            acts
        })?;
        owned(py, z.into_iter().map(|a| a as i64).collect(), &[b])
    }
}

impl NativePolicy {
    /// Logits of every row, then `post(rng, logits, probs scratch)`.
    fn map_obs<'py>(
        &self,
        py: Python<'py>,
        obs: &PyReadonlyArrayDyn<'py, f64>,
        post: impl FnOnce(&mut ChaCha8Rng, Vec<f64>, &mut [f64]) -> Vec<f64> + Send,
    ) -> PyResult<(usize, Vec<f64>)> {
        let (od, na) = (self.obs_dim, self.num_actions);
        let b = match obs.shape() {
            [b, n] if *n == od => *b,
            s => {
                return Err(CircuitError::new_err(format!(
                    "observations: expected shape (batch, {od}), got {s:?}"
                )))
            }
        };
        let x = flat(obs);
        let x = &*x;
        let out = py.detach(|| {
            let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
            let (actor, rng) = &mut *g;
            let mut z = vec![0.0; b * na];
            for (row, o) in x.chunks_exact(od.max(1)).zip(z.chunks_exact_mut(na)) {
                actor.logits(row, o);
            }
            let mut probs = vec![0.0; na];
            post(rng, z, &mut probs)
        });
        Ok((b, out))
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
