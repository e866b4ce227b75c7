//! CartPole-v0/v1 with gymnasium 1.x's exact dynamics (f64, same operation order), termination,
//! seeded resets (SeedSequence + PCG64) and f32 observations.

use super::{discrete_action, write_obs_f32, Action, Env, EnvError, EnvSpec, Space, Step};
use crate::rl::seed::Pcg64;
use serde::{Deserialize, Serialize};

const GRAVITY: f64 = 9.8;
const MASSCART: f64 = 1.0;
const MASSPOLE: f64 = 0.1;
const TOTAL_MASS: f64 = MASSPOLE + MASSCART;
const LENGTH: f64 = 0.5;
const POLEMASS_LENGTH: f64 = MASSPOLE * LENGTH;
const FORCE_MAG: f64 = 10.0;
const TAU: f64 = 0.02;
/// 12 degrees in radians, computed as gymnasium does: 12 * 2 * pi / 360.
const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
const X_THRESHOLD: f64 = 2.4;

/// Which CartPole observation components a training config feeds the agent (the paper's
/// restricted task or gymnasium's full observation); the trainer does the selecting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObsMode {
    /// (pole angle, pole angular velocity): components 2 and 3, the paper's restricted task.
    Restricted,
    /// (x, x_dot, theta, theta_dot): gymnasium's observation.
    Full,
}

/// The CartPole environment (gymnasium `CartPoleEnv`, without its time limit: `make` wraps it
/// in `TimeLimit`).
#[derive(Clone, Debug)]
pub struct CartPole {
    /// Internal f64 state `[x, x_dot, theta, theta_dot]`.
    pub state: [f64; 4],
    spec: EnvSpec,
    rng: Pcg64,
}

/// gymnasium's observation bounds: `high = [2 x_threshold, inf, 2 theta_threshold, inf]` as
/// float32, `low = -high`.
fn observation_space() -> Space {
    let high: Vec<f64> = [
        2.0 * X_THRESHOLD,
        f64::INFINITY,
        2.0 * THETA_THRESHOLD,
        f64::INFINITY,
    ]
    .iter()
    .map(|&v| f64::from(v as f32))
    .collect();
    Space::Box {
        low: high.iter().map(|v| -v).collect(),
        high,
    }
}

fn spec(id: &str, max_episode_steps: usize, reward_threshold: f64) -> EnvSpec {
    EnvSpec {
        id: id.into(),
        observation: observation_space(),
        action: Space::Discrete(2),
        max_episode_steps: Some(max_episode_steps),
        reward_threshold: Some(reward_threshold),
    }
}

impl CartPole {
    /// `CartPole-v1` (registered limit 500 steps, solved at 475), its resets reproducing
    /// gymnasium's `env.reset(seed=seed)` followed by unseeded `env.reset()` calls.
    pub fn v1(seed: u64) -> Self {
        Self::with_spec(seed, spec("CartPole-v1", 500, 475.0))
    }

    /// `CartPole-v0` (registered limit 200 steps, solved at 195): the same dynamics as v1.
    pub fn v0(seed: u64) -> Self {
        Self::with_spec(seed, spec("CartPole-v0", 200, 195.0))
    }

    fn with_spec(seed: u64, spec: EnvSpec) -> Self {
        CartPole {
            state: [0.0; 4],
            spec,
            rng: Pcg64::from_seed(seed),
        }
    }

    /// Put the environment into a given internal state (as the reference generator does with
    /// `env.unwrapped.state = ...`).
    pub fn set_state(&mut self, state: [f64; 4]) {
        self.state = state;
    }

    /// The full observation as gymnasium returns it: each component rounded to f32.
    pub fn full_obs_f32(&self) -> [f32; 4] {
        self.state.map(|v| v as f32)
    }

    /// One step of the dynamics on the internal state (gymnasium `CartPoleEnv.step`, Euler).
    pub fn physics(&mut self, action: usize) {
        let [x, x_dot, theta, theta_dot] = self.state;
        let force = if action == 1 { FORCE_MAG } else { -FORCE_MAG };
        let costheta = theta.cos();
        let sintheta = theta.sin();
        // Python evaluates `pml * np.square(theta_dot) * s` left to right: pml * (td^2), then * s.
        let temp = (force + POLEMASS_LENGTH * (theta_dot * theta_dot) * sintheta) / TOTAL_MASS;
        let thetaacc = (GRAVITY * sintheta - costheta * temp)
            / (LENGTH * (4.0 / 3.0 - MASSPOLE * (costheta * costheta) / TOTAL_MASS));
        let xacc = temp - POLEMASS_LENGTH * thetaacc * costheta / TOTAL_MASS;
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * xacc,
            theta + TAU * theta_dot,
            theta_dot + TAU * thetaacc,
        ];
    }

    /// Termination test on the f64 state, written as gymnasium's four comparisons (a NaN state
    /// is not terminal there; `!range.contains` would differ).
    #[allow(clippy::manual_range_contains)]
    pub fn is_terminal(&self) -> bool {
        let [x, _, theta, _] = self.state;
        x < -X_THRESHOLD || x > X_THRESHOLD || theta < -THETA_THRESHOLD || theta > THETA_THRESHOLD
    }
}

impl Env for CartPole {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError> {
        // np_random.uniform(-0.05, 0.05, size=(4,)): four draws in order.
        for i in 0..4 {
            self.state[i] = self.rng.uniform(-0.05, 0.05);
        }
        write_obs_f32(&self.spec, &self.full_obs_f32(), obs)
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError> {
        let a = discrete_action(&self.spec, action)?;
        self.physics(a);
        write_obs_f32(&self.spec, &self.full_obs_f32(), obs)?;
        Ok(Step {
            // gymnasium gives reward 1 on every step, including the terminating one.
            reward: 1.0,
            terminated: self.is_terminal(),
            truncated: false,
        })
    }

    fn rng_words(&self) -> Vec<u64> {
        self.rng.to_words().to_vec()
    }

    fn set_rng_words(&mut self, words: &[u64]) -> Result<(), String> {
        self.rng = Pcg64::from_words(words)?;
        Ok(())
    }
}
