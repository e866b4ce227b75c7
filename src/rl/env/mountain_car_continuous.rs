//! MountainCarContinuous-v0 as gymnasium 1.x with numpy 2 computes it: a float32 force clipped
//! to [-1, 1], a float32 state after every step (float64 after a reset), numpy's float32
//! arithmetic where a float32 meets a Python float, reward 100 at the goal minus 0.1 a^2.

use super::mountain_car::{observation_space, MAX_POSITION, MAX_SPEED, MIN_POSITION};
use super::{continuous_action, write_obs_f32, Action, Env, EnvError, EnvSpec, Space, Step};
use crate::rl::seed::Pcg64;

const MIN_ACTION: f64 = -1.0;
const MAX_ACTION: f64 = 1.0;
/// 0.45 here (0.5 in the discrete car).
const GOAL_POSITION: f64 = 0.45;
const GOAL_VELOCITY: f64 = 0.0;
const POWER: f64 = 0.0015;
const GRAVITY: f64 = 0.0025;

/// A number as numpy types it inside one step: a scalar of the state's dtype (float64 right
/// after a reset, float32 after a step) or a Python float. numpy 2 (NEP 50) treats a Python
/// float as "weak": an operation or comparison with a float32 scalar casts it to float32 and
/// stays in float32.
#[derive(Clone, Copy, Debug)]
enum Num {
    State(f64),
    Python(f64),
}

/// Arithmetic and comparisons in the state's dtype.
#[derive(Clone, Copy, Debug)]
struct StateDtype {
    f32: bool,
}

impl StateDtype {
    /// The value an operand takes in the state's dtype.
    fn cast(self, x: f64) -> f64 {
        if self.f32 {
            f64::from(x as f32)
        } else {
            x
        }
    }

    fn value(self, n: Num) -> f64 {
        match n {
            Num::State(v) => v,
            Num::Python(v) => self.cast(v),
        }
    }

    /// `a + b` for a state scalar `a` and any `b`: the result is a state scalar. (Rounding the
    /// exact f64 sum of two float32 values to f32 gives the float32 sum.)
    fn add(self, a: f64, b: Num) -> f64 {
        self.cast(a + self.value(b))
    }

    /// `n > c` for a Python float `c`.
    fn gt(self, n: Num, c: f64) -> bool {
        match n {
            Num::State(v) => v > self.cast(c),
            Num::Python(v) => v > c,
        }
    }

    fn lt(self, n: Num, c: f64) -> bool {
        match n {
            Num::State(v) => v < self.cast(c),
            Num::Python(v) => v < c,
        }
    }

    fn ge(self, n: Num, c: f64) -> bool {
        match n {
            Num::State(v) => v >= self.cast(c),
            Num::Python(v) => v >= c,
        }
    }

    fn eq(self, n: Num, c: f64) -> bool {
        match n {
            Num::State(v) => v == self.cast(c),
            Num::Python(v) => v == c,
        }
    }
}

fn raw(n: Num) -> f64 {
    match n {
        Num::State(v) | Num::Python(v) => v,
    }
}

/// The continuous mountain car (gymnasium `Continuous_MountainCarEnv` without its time limit).
#[derive(Clone, Debug)]
pub struct MountainCarContinuous {
    /// Internal state `[position, velocity]`.
    pub state: [f64; 2],
    /// Whether `state` is gymnasium's float32 array (after a step) or its float64 one (after a
    /// reset): the first step of an episode computes in float64.
    state_is_f32: bool,
    spec: EnvSpec,
    rng: Pcg64,
}

impl MountainCarContinuous {
    /// `MountainCarContinuous-v0` (limit 999 steps, solved at 90), its resets reproducing
    /// gymnasium's `env.reset(seed=seed)` followed by unseeded `env.reset()` calls.
    pub fn v0(seed: u64) -> Self {
        MountainCarContinuous {
            state: [0.0; 2],
            state_is_f32: false,
            spec: EnvSpec {
                id: "MountainCarContinuous-v0".into(),
                observation: observation_space(),
                action: Space::Box {
                    low: vec![MIN_ACTION],
                    high: vec![MAX_ACTION],
                },
                max_episode_steps: Some(999),
                reward_threshold: Some(90.0),
            },
            rng: Pcg64::from_seed(seed),
        }
    }

    /// The observation: the state rounded to float32.
    pub fn obs_f32(&self) -> [f32; 2] {
        self.state.map(|v| v as f32)
    }

    /// One step for the float32 action `a` (gymnasium's operation order):
    ///   force = min(max(a, -1), 1)
    ///   v <- v + (force * power - 0.0025 cos(3 x)), then clipped to +-max_speed
    ///   x <- x + v, clipped to [min_position, max_position]; v <- 0 at the left wall if v < 0
    /// Returns whether the goal is reached.
    pub fn physics(&mut self, a: f32) -> bool {
        let dt = StateDtype {
            f32: self.state_is_f32,
        };
        let [position, velocity] = self.state;
        // Python's min/max keep the float32 action unless a bound replaces it (a Python float).
        let a = f64::from(a);
        let force = if MIN_ACTION > a {
            Num::Python(MIN_ACTION)
        } else if MAX_ACTION < a {
            Num::Python(MAX_ACTION)
        } else {
            Num::State(a)
        };
        // force * power: float32 (weak Python float) for the float32 action, else a Python float.
        let thrust = match force {
            Num::State(f) => Num::State(f64::from(f as f32 * POWER as f32)),
            Num::Python(f) => Num::Python(f * POWER),
        };
        // 3 * position stays in the state's dtype; math.cos returns a Python float.
        let hill = GRAVITY * dt.cast(3.0 * position).cos();
        let dv = match thrust {
            Num::State(t) => Num::State(f64::from(t as f32 - hill as f32)),
            Num::Python(t) => Num::Python(t - hill),
        };
        // The float32 `dv` is exact in the f64 state dtype, so `add` sees it as a state scalar.
        let mut velocity = Num::State(dt.add(velocity, dv));
        if dt.gt(velocity, MAX_SPEED) {
            velocity = Num::Python(MAX_SPEED);
        }
        if dt.lt(velocity, -MAX_SPEED) {
            velocity = Num::Python(-MAX_SPEED);
        }
        let mut position = Num::State(dt.add(position, velocity));
        if dt.gt(position, MAX_POSITION) {
            position = Num::Python(MAX_POSITION);
        }
        if dt.lt(position, MIN_POSITION) {
            position = Num::Python(MIN_POSITION);
        }
        if dt.eq(position, MIN_POSITION) && raw(velocity) < 0.0 {
            velocity = Num::Python(0.0);
        }
        let terminated = dt.ge(position, GOAL_POSITION) && raw(velocity) >= GOAL_VELOCITY;
        // np.array([position, velocity], dtype=float32)
        self.state = [
            f64::from(raw(position) as f32),
            f64::from(raw(velocity) as f32),
        ];
        self.state_is_f32 = true;
        terminated
    }
}

impl Env for MountainCarContinuous {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError> {
        // [np_random.uniform(-0.6, -0.4), 0] as a float64 array: one draw.
        self.state = [self.rng.uniform(-0.6, -0.4), 0.0];
        self.state_is_f32 = false;
        write_obs_f32(&self.spec, &self.obs_f32(), obs)
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError> {
        // The action reaches gymnasium as a float32 array (the space's dtype).
        let a = continuous_action(&self.spec, action)?[0] as f32;
        let terminated = self.physics(a);
        write_obs_f32(&self.spec, &self.obs_f32(), obs)?;
        // reward = (100 if terminated else 0) - pow(a, 2) * 0.1 on the unclipped action; the
        // square of a float32 is exact in f64, so pow(a, 2) is a * a.
        let a = f64::from(a);
        let base = if terminated { 100.0 } else { 0.0 };
        Ok(Step {
            reward: base - a * a * 0.1,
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
