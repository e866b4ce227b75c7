//! MountainCar-v0 as gymnasium 1.x computes it (Moore 1990): three discrete pushes, velocity
//! and position clipped, the left wall stops the car, f64 state, f32 observations.

use super::{discrete_action, write_obs_f32, Action, Env, EnvError, EnvSpec, Space, Step};
use crate::rl::seed::Pcg64;

pub(super) const MIN_POSITION: f64 = -1.2;
pub(super) const MAX_POSITION: f64 = 0.6;
pub(super) const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.5;
const GOAL_VELOCITY: f64 = 0.0;
const FORCE: f64 = 0.001;
const GRAVITY: f64 = 0.0025;

/// gymnasium's bounds `[min_position, -max_speed]`, `[max_position, max_speed]` as float32.
pub(super) fn observation_space() -> Space {
    let f = |v: f64| f64::from(v as f32);
    Space::Box {
        low: vec![f(MIN_POSITION), f(-MAX_SPEED)],
        high: vec![f(MAX_POSITION), f(MAX_SPEED)],
    }
}

/// The discrete mountain car (gymnasium `MountainCarEnv` without its time limit).
#[derive(Clone, Debug)]
pub struct MountainCar {
    /// Internal f64 state `[position, velocity]`.
    pub state: [f64; 2],
    spec: EnvSpec,
    rng: Pcg64,
}

impl MountainCar {
    /// `MountainCar-v0` (limit 200 steps, solved at -110), its resets reproducing gymnasium's
    /// `env.reset(seed=seed)` followed by unseeded `env.reset()` calls.
    pub fn v0(seed: u64) -> Self {
        MountainCar {
            state: [0.0; 2],
            spec: EnvSpec {
                id: "MountainCar-v0".into(),
                observation: observation_space(),
                action: Space::Discrete(3),
                max_episode_steps: Some(200),
                reward_threshold: Some(-110.0),
            },
            rng: Pcg64::from_seed(seed),
        }
    }

    /// The observation: the state rounded to float32.
    pub fn obs_f32(&self) -> [f32; 2] {
        self.state.map(|v| v as f32)
    }

    /// One step of the dynamics in gymnasium's order:
    ///   v <- clip(v + ((a - 1) force + cos(3 x) (-gravity)), -max_speed, max_speed)
    ///   x <- clip(x + v, min_position, max_position); v <- 0 at the left wall if v < 0.
    /// Returns whether the goal is reached.
    pub fn physics(&mut self, action: usize) -> bool {
        let [mut position, mut velocity] = self.state;
        let push = (action as f64 - 1.0) * FORCE;
        velocity += push + (3.0 * position).cos() * (-GRAVITY);
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        position += velocity;
        position = position.clamp(MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        self.state = [position, velocity];
        position >= GOAL_POSITION && velocity >= GOAL_VELOCITY
    }
}

impl Env for MountainCar {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError> {
        // [np_random.uniform(-0.6, -0.4), 0]: one draw.
        self.state = [self.rng.uniform(-0.6, -0.4), 0.0];
        write_obs_f32(&self.spec, &self.obs_f32(), obs)
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError> {
        let a = discrete_action(&self.spec, action)?;
        let terminated = self.physics(a);
        write_obs_f32(&self.spec, &self.obs_f32(), obs)?;
        Ok(Step {
            reward: -1.0,
            terminated,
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
