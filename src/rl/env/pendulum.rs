//! Pendulum-v1 as gymnasium 1.x with numpy 2 computes it: a float32 torque clipped to
//! [-2, 2], semi-implicit Euler with dt = 0.05, angular velocity clipped to [-8, 8], cost
//! `angle_normalize(th)^2 + 0.1 thdot^2 + 0.001 u^2`, f64 state, f32 observations.

use super::{
    continuous_action, numpy_square, numpy_square_f32, write_obs_f32, Action, Env, EnvError,
    EnvSpec, Space, Step,
};
use crate::rl::seed::Pcg64;
use std::f64::consts::PI;

const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f64 = 2.0;
const DT: f64 = 0.05;
const G: f64 = 10.0;
const M: f64 = 1.0;
const L: f64 = 1.0;

/// `((x + pi) mod 2 pi) - pi` with Python's (and numpy's) floored modulo: `fmod`, then one
/// period added when the remainder's sign differs from the divisor's.
fn angle_normalize(x: f64) -> f64 {
    let period = 2.0 * PI;
    let mut r = (x + PI) % period;
    if r != 0.0 {
        if (r < 0.0) != (period < 0.0) {
            r += period;
        }
    } else {
        // numpy gives the zero the divisor's sign.
        r = 0.0;
    }
    r - PI
}

/// The inverted pendulum swing-up (gymnasium `PendulumEnv` without its time limit, g = 10).
#[derive(Clone, Debug)]
pub struct Pendulum {
    /// Internal f64 state `[theta, theta_dot]`.
    pub state: [f64; 2],
    spec: EnvSpec,
    rng: Pcg64,
}

impl Pendulum {
    /// `Pendulum-v1` (limit 200 steps, no reward threshold), its resets reproducing gymnasium's
    /// `env.reset(seed=seed)` followed by unseeded `env.reset()` calls.
    pub fn v1(seed: u64) -> Self {
        let high: Vec<f64> = [1.0, 1.0, MAX_SPEED]
            .iter()
            .map(|&v| f64::from(v as f32))
            .collect();
        Pendulum {
            state: [0.0; 2],
            spec: EnvSpec {
                id: "Pendulum-v1".into(),
                observation: Space::Box {
                    low: high.iter().map(|v| -v).collect(),
                    high,
                },
                action: Space::Box {
                    low: vec![-MAX_TORQUE],
                    high: vec![MAX_TORQUE],
                },
                max_episode_steps: Some(200),
                reward_threshold: None,
            },
            rng: Pcg64::from_seed(seed),
        }
    }

    /// The observation `[cos th, sin th, thdot]` as float32.
    pub fn obs_f32(&self) -> [f32; 3] {
        let [th, thdot] = self.state;
        [th.cos() as f32, th.sin() as f32, thdot as f32]
    }

    /// One step for the float32 torque `u` (already clipped); returns the cost of the state
    /// before the step. numpy 2 evaluates a Python float times a float32 in float32, so
    /// `0.001 * u^2` and `3 / (m l^2) * u` are float32 products:
    ///   cost = angle_normalize(th)^2 + 0.1 thdot^2 + 0.001 u^2
    ///   thdot' = clip(thdot + (3 g / (2 l) sin th + 3 / (m l^2) u) dt, -8, 8)
    ///   th' = th + thdot' dt
    pub fn physics(&mut self, u: f32) -> f64 {
        let [th, thdot] = self.state;
        let control_cost = 0.001_f32 * numpy_square_f32(u);
        let cost =
            numpy_square(angle_normalize(th)) + 0.1 * numpy_square(thdot) + f64::from(control_cost);
        let gravity_term = 3.0 * G / (2.0 * L) * th.sin();
        let torque_term = (3.0 / (M * (L * L))) as f32 * u;
        let new_thdot =
            (thdot + (gravity_term + f64::from(torque_term)) * DT).clamp(-MAX_SPEED, MAX_SPEED);
        let new_th = th + new_thdot * DT;
        self.state = [new_th, new_thdot];
        cost
    }
}

impl Env for Pendulum {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError> {
        // np_random.uniform(low=[-pi, -1], high=[pi, 1]): two draws in order.
        self.state = [self.rng.uniform(-PI, PI), self.rng.uniform(-1.0, 1.0)];
        write_obs_f32(&self.spec, &self.obs_f32(), obs)
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError> {
        // The torque reaches gymnasium as a float32 array; np.clip keeps it float32.
        let u = (continuous_action(&self.spec, action)?[0] as f32)
            .clamp(-MAX_TORQUE as f32, MAX_TORQUE as f32);
        let cost = self.physics(u);
        write_obs_f32(&self.spec, &self.obs_f32(), obs)?;
        Ok(Step {
            reward: -cost,
            terminated: false,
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
