//! CartPole with gymnasium 1.x's exact dynamics (f64, same operation order), termination,
//! time-limit truncation, seeded resets (SeedSequence + PCG64) and f32 observations.

use super::{Env, Step};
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

/// Which state features the agent sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObsMode {
    /// (pole angle, pole angular velocity): the paper's restricted task.
    Restricted,
    /// (x, x_dot, theta, theta_dot): gymnasium's observation.
    Full,
}

/// The CartPole environment.
#[derive(Clone, Debug)]
pub struct CartPole {
    /// Internal f64 state `[x, x_dot, theta, theta_dot]`.
    pub state: [f64; 4],
    pub horizon: usize,
    pub mode: ObsMode,
    steps: usize,
    rng: Pcg64,
}

impl CartPole {
    /// A CartPole whose resets reproduce gymnasium's `env.reset(seed=seed)` followed by
    /// unseeded `env.reset()` calls.
    pub fn new(seed: u64, horizon: usize, mode: ObsMode) -> Self {
        CartPole {
            state: [0.0; 4],
            horizon,
            mode,
            steps: 0,
            rng: Pcg64::from_seed(seed),
        }
    }

    /// Put the environment into a given internal state (as the reference generator does with
    /// `env.unwrapped.state = ...`), restarting the step counter.
    pub fn set_state(&mut self, state: [f64; 4]) {
        self.state = state;
        self.steps = 0;
    }

    /// The full observation as gymnasium returns it: each component rounded to f32.
    pub fn full_obs_f32(&self) -> [f32; 4] {
        self.state.map(|v| v as f32)
    }

    fn write_obs(&self, obs: &mut [f64]) {
        let f = self.full_obs_f32();
        match self.mode {
            ObsMode::Full => {
                for (o, v) in obs.iter_mut().zip(f) {
                    *o = f64::from(v);
                }
            }
            ObsMode::Restricted => {
                obs[0] = f64::from(f[2]);
                obs[1] = f64::from(f[3]);
            }
        }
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
    fn obs_dim(&self) -> usize {
        match self.mode {
            ObsMode::Full => 4,
            ObsMode::Restricted => 2,
        }
    }

    fn num_actions(&self) -> usize {
        2
    }

    fn reset(&mut self, obs: &mut [f64]) {
        // np_random.uniform(-0.05, 0.05, size=(4,)): four draws in order.
        for i in 0..4 {
            self.state[i] = self.rng.uniform(-0.05, 0.05);
        }
        self.steps = 0;
        self.write_obs(obs);
    }

    fn step(&mut self, action: usize, obs: &mut [f64]) -> Step {
        self.physics(action);
        self.steps += 1;
        self.write_obs(obs);
        Step {
            // gymnasium gives reward 1 on every step, including the terminating one.
            reward: 1.0,
            terminated: self.is_terminal(),
            truncated: self.steps >= self.horizon,
        }
    }

    fn rng_words(&self) -> Vec<u64> {
        let (s, i) = self.rng.parts();
        vec![(s >> 64) as u64, s as u64, (i >> 64) as u64, i as u64]
    }

    fn set_rng_words(&mut self, w: &[u64]) -> Result<(), String> {
        if w.len() != 4 {
            return Err(format!("CartPole RNG state needs 4 words, got {}", w.len()));
        }
        let s = (u128::from(w[0]) << 64) | u128::from(w[1]);
        let i = (u128::from(w[2]) << 64) | u128::from(w[3]);
        if i & 1 == 0 {
            return Err("CartPole RNG increment must be odd".into());
        }
        self.rng = Pcg64::from_parts(s, i);
        Ok(())
    }
}
