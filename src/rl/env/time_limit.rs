//! gymnasium's `TimeLimit` wrapper: truncates an episode after `max_episode_steps` steps.

use super::{Action, Env, EnvError, EnvSpec, Step};

/// An environment whose episodes are truncated at a step limit. gymnasium counts the steps
/// since the last reset and sets `truncated` on the step where the count reaches the limit,
/// whether or not that step also terminates.
#[derive(Clone, Debug)]
pub struct TimeLimit<E> {
    inner: E,
    spec: EnvSpec,
    elapsed: usize,
}

impl<E: Env> TimeLimit<E> {
    /// `inner` limited to `limit` steps, or to the limit its spec registers when `None`. A limit
    /// of 0 is refused, as gymnasium refuses it.
    pub fn new(inner: E, limit: Option<usize>) -> Result<Self, EnvError> {
        let mut spec = inner.spec().clone();
        if let Some(l) = limit {
            if l == 0 {
                return Err(EnvError::Invalid {
                    id: spec.id,
                    reason: "max_episode_steps must be >= 1".into(),
                });
            }
            spec.max_episode_steps = Some(l);
        }
        Ok(TimeLimit {
            inner,
            spec,
            elapsed: 0,
        })
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The wrapped environment, mutably (to set a state, as gymnasium's `env.unwrapped`).
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Steps since the last reset.
    pub fn elapsed_steps(&self) -> usize {
        self.elapsed
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError> {
        self.elapsed = 0;
        self.inner.reset(obs)
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError> {
        let mut step = self.inner.step(action, obs)?;
        self.elapsed += 1;
        if let Some(limit) = self.spec.max_episode_steps {
            step.truncated |= self.elapsed >= limit;
        }
        Ok(step)
    }

    fn rng_words(&self) -> Vec<u64> {
        self.inner.rng_words()
    }

    fn set_rng_words(&mut self, words: &[u64]) -> Result<(), String> {
        self.inner.set_rng_words(words)
    }
}
