//! An agent's environments as its actor sees them: N seeded copies of one environment stepped
//! in lockstep, the observation view (`--obs` components of a Box, the one-hot of a Discrete)
//! and the action mapping (a categorical index, or a Gaussian sample clipped to the Box).

use super::config::Config;
use super::env::{self, Action, Env, EnvError, EnvSpec, Space, Step};

/// How the actor sees one observation of the environment.
#[derive(Clone, Debug, PartialEq)]
pub enum ObsView {
    /// The components at these indices of a Box observation, in this order.
    Select(Vec<usize>),
    /// The whole Box observation of this many values.
    All(usize),
    /// A Discrete(n) observation as n values, 1 at its index and 0 elsewhere.
    OneHot(usize),
}

impl ObsView {
    /// The view `cfg.obs` selects on observations of `space`.
    pub fn new(cfg: &Config, space: &Space) -> Result<Self, String> {
        match space {
            Space::Discrete(n) => {
                cfg.obs_components(1, true)?;
                Ok(ObsView::OneHot(*n))
            }
            Space::Box { low, .. } => Ok(match cfg.obs_components(low.len(), false)? {
                Some(c) => ObsView::Select(c),
                None => ObsView::All(low.len()),
            }),
        }
    }

    /// Values the actor sees.
    pub fn len(&self) -> usize {
        match self {
            ObsView::Select(c) => c.len(),
            ObsView::All(n) | ObsView::OneHot(n) => *n,
        }
    }

    /// True when the actor sees nothing (never for a built view).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// What the view shows, for messages: `components 2,3`, `all 4 components`, `one-hot of 16`.
    pub fn describe(&self) -> String {
        match self {
            ObsView::Select(c) => {
                let l: Vec<String> = c.iter().map(|i| i.to_string()).collect();
                format!("components {}", l.join(","))
            }
            ObsView::All(n) => format!("all {n} components"),
            ObsView::OneHot(n) => format!("one-hot of {n}"),
        }
    }

    /// The actor's view `out` of the environment's observation `raw`. A Discrete index outside
    /// `0..n` (which a correct environment never returns) gives all zeros.
    pub fn apply(&self, raw: &[f64], out: &mut [f64]) {
        match self {
            ObsView::Select(c) => {
                for (o, &i) in out.iter_mut().zip(c) {
                    *o = raw[i];
                }
            }
            ObsView::All(_) => out.copy_from_slice(raw),
            ObsView::OneHot(n) => {
                out.iter_mut().for_each(|o| *o = 0.0);
                let i = raw[0];
                if i >= 0.0 && (i as usize) < *n {
                    out[i as usize] = 1.0;
                }
            }
        }
    }
}

/// `num_envs` copies of the configured environment for one agent.
pub struct VecEnv {
    envs: Vec<Box<dyn Env>>,
    spec: EnvSpec,
    view: ObsView,
    /// The environment's own observation (scratch).
    raw: Vec<f64>,
    /// A Box action clipped to its bounds (scratch).
    clipped: Vec<f64>,
}

impl VecEnv {
    /// Copy `j` of `n` has its resets seeded by `seed + j` (gymnasium's vector-env convention),
    /// so copy 0 is the single environment of a one-copy run.
    pub fn new(cfg: &Config, seed: u64, n: usize) -> Result<Self, EnvError> {
        let limit = (cfg.horizon > 0).then_some(cfg.horizon);
        let mut envs = Vec::with_capacity(n);
        for j in 0..n {
            envs.push(env::make_with_python(
                &cfg.env,
                seed.wrapping_add(j as u64),
                limit,
                cfg.python.as_deref(),
            )?);
        }
        let spec = match envs.first() {
            Some(e) => e.spec().clone(),
            None => {
                return Err(EnvError::Invalid {
                    id: cfg.env.clone(),
                    reason: "num_envs must be >= 1".into(),
                })
            }
        };
        let view = ObsView::new(cfg, &spec.observation).map_err(|reason| EnvError::Invalid {
            id: spec.id.clone(),
            reason,
        })?;
        Ok(VecEnv {
            raw: vec![0.0; spec.observation.value_len()],
            clipped: vec![0.0; spec.action.value_len()],
            envs,
            spec,
            view,
        })
    }

    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    pub fn view(&self) -> &ObsView {
        &self.view
    }

    /// The Box bounds `(low, high)` of each value the actor sees; one-hot entries get
    /// `(-inf, inf)` (they have no Box bounds to rescale by).
    pub fn view_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.view.len();
        match (&self.view, &self.spec.observation) {
            (ObsView::Select(c), Space::Box { low, high }) => (
                c.iter().map(|&i| low[i]).collect(),
                c.iter().map(|&i| high[i]).collect(),
            ),
            (ObsView::All(_), Space::Box { low, high }) => (low.clone(), high.clone()),
            _ => (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n]),
        }
    }

    /// Values per observation the actor sees.
    pub fn obs_dim(&self) -> usize {
        self.view.len()
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Reset copy `j`, writing the actor's view of its first observation into `obs`.
    pub fn reset(&mut self, j: usize, obs: &mut [f64]) -> Result<(), EnvError> {
        self.envs[j].reset(&mut self.raw)?;
        self.view.apply(&self.raw, obs);
        Ok(())
    }

    /// Step copy `j` with the distribution's `action` (a categorical index as a number, or a
    /// Gaussian sample, clipped to the Box's bounds as CleanRL's continuous PPO does; the
    /// trainer keeps the unclipped sample for the log-probability).
    pub fn step(&mut self, j: usize, action: &[f64], obs: &mut [f64]) -> Result<Step, EnvError> {
        let step = match &self.spec.action {
            Space::Discrete(_) => {
                self.envs[j].step(Action::Discrete(action[0] as usize), &mut self.raw)?
            }
            Space::Box { low, high } => {
                for (((c, &a), &lo), &hi) in self.clipped.iter_mut().zip(action).zip(low).zip(high)
                {
                    // numpy's clip; a NaN stays NaN, for the environment to refuse.
                    *c = if a < lo {
                        lo
                    } else if a > hi {
                        hi
                    } else {
                        a
                    };
                }
                self.envs[j].step(Action::Continuous(&self.clipped), &mut self.raw)?
            }
        };
        self.view.apply(&self.raw, obs);
        Ok(step)
    }

    /// Every copy's generator words, copy 0 first.
    pub fn rng_words(&self) -> Vec<Vec<u64>> {
        self.envs.iter().map(|e| e.rng_words()).collect()
    }

    /// Restore copy `j`'s generator words.
    pub fn set_rng_words(&mut self, j: usize, words: &[u64]) -> Result<(), String> {
        match self.envs.get_mut(j) {
            Some(e) => e.set_rng_words(words),
            None => Err(format!("no environment copy {j}")),
        }
    }
}
