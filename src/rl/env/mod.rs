//! The environment interface the trainer talks to, and the environments behind it.
//!
//! Kept deliberately small so that more environments (including ones served by an external
//! process) can be added without touching the trainer.

pub mod cartpole;

pub use cartpole::{CartPole, ObsMode};

/// Outcome of one environment step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub reward: f64,
    /// The MDP reached a terminal state: no bootstrapping.
    pub terminated: bool,
    /// The episode was cut by the time limit: bootstrap with V(next obs).
    pub truncated: bool,
}

/// A seeded, episodic, discrete-action environment.
pub trait Env: Send {
    fn obs_dim(&self) -> usize;
    fn num_actions(&self) -> usize;
    /// Start a new episode, drawing the initial state from the environment's own generator;
    /// writes the first observation into `obs` (length `obs_dim`).
    fn reset(&mut self, obs: &mut [f64]);
    /// Apply `action`, write the next observation into `obs`.
    fn step(&mut self, action: usize, obs: &mut [f64]) -> Step;
    /// Generator state between episodes (for checkpoints), as opaque words.
    fn rng_words(&self) -> Vec<u64>;
    /// Restore what `rng_words` returned; `Err` with a reason if the words are malformed.
    fn set_rng_words(&mut self, words: &[u64]) -> Result<(), String>;
}
