//! Acrobot-v1 as gymnasium 1.x computes it: the "book" dynamics (Sutton & Barto, 1998) of two
//! links with torque on the joint between them, one RK4 step of 0.2 s per action, angles wrapped
//! to [-pi, pi], velocities bounded, the float32 state of a fresh reset, f32 observations.

use super::{
    discrete_action, numpy_square, write_obs_f32, Action, Env, EnvError, EnvSpec, Space, Step,
};
use crate::rl::seed::Pcg64;
use std::f64::consts::PI;

/// Integration step of one action (s).
const DT: f64 = 0.2;
const LINK_LENGTH_1: f64 = 1.0;
const LINK_MASS_1: f64 = 1.0;
const LINK_MASS_2: f64 = 1.0;
/// Position of each link's centre of mass along the link.
const LINK_COM_POS_1: f64 = 0.5;
const LINK_COM_POS_2: f64 = 0.5;
/// Moment of inertia of both links.
const LINK_MOI: f64 = 1.0;
const MAX_VEL_1: f64 = 4.0 * PI;
const MAX_VEL_2: f64 = 9.0 * PI;
const GRAVITY: f64 = 9.8;
/// Torque of actions 0, 1, 2.
const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];

/// The Acrobot environment (gymnasium `AcrobotEnv` without its time limit, no torque noise).
#[derive(Clone, Debug)]
pub struct Acrobot {
    /// Internal state `[theta1, theta2, dtheta1, dtheta2]`: float32 values after a reset
    /// (gymnasium stores the reset state as a float32 array), float64 after a step.
    pub state: [f64; 4],
    spec: EnvSpec,
    rng: Pcg64,
}

impl Acrobot {
    /// `Acrobot-v1` (limit 500 steps, solved at -100), its resets reproducing gymnasium's
    /// `env.reset(seed=seed)` followed by unseeded `env.reset()` calls.
    pub fn v1(seed: u64) -> Self {
        let high: Vec<f64> = [1.0, 1.0, 1.0, 1.0, MAX_VEL_1, MAX_VEL_2]
            .iter()
            .map(|&v| f64::from(v as f32))
            .collect();
        Acrobot {
            state: [0.0; 4],
            spec: EnvSpec {
                id: "Acrobot-v1".into(),
                observation: Space::Box {
                    low: high.iter().map(|v| -v).collect(),
                    high,
                },
                action: Space::Discrete(3),
                max_episode_steps: Some(500),
                reward_threshold: Some(-100.0),
            },
            rng: Pcg64::from_seed(seed),
        }
    }

    /// The observation `[cos th1, sin th1, cos th2, sin th2, dth1, dth2]` as float32: the f64
    /// functions rounded to f32. After a reset numpy evaluates cos/sin of the float32 angles in
    /// float32, with SIMD kernels that are not always correctly rounded; the correctly rounded
    /// value (which this gives) is what the reference resets hold.
    pub fn obs_f32(&self) -> [f32; 6] {
        let [t1, t2, d1, d2] = self.state;
        [
            t1.cos() as f32,
            t1.sin() as f32,
            t2.cos() as f32,
            t2.sin() as f32,
            d1 as f32,
            d2 as f32,
        ]
    }

    /// The tip is above the bar: `-cos th1 - cos(th2 + th1) > 1`.
    pub fn is_terminal(&self) -> bool {
        let [t1, t2, _, _] = self.state;
        -t1.cos() - (t2 + t1).cos() > 1.0
    }

    /// One action's worth of dynamics: RK4 over [0, DT], then wrap and bound.
    pub fn physics(&mut self, action: usize) {
        let [t1, t2, d1, d2] = self.state;
        let augmented = [t1, t2, d1, d2, AVAIL_TORQUE[action]];
        let ns = rk4_step(augmented, DT);
        self.state = [
            wrap(ns[0], -PI, PI),
            wrap(ns[1], -PI, PI),
            bound(ns[2], -MAX_VEL_1, MAX_VEL_1),
            bound(ns[3], -MAX_VEL_2, MAX_VEL_2),
        ];
    }
}

/// Time derivative of the augmented state `[th1, th2, dth1, dth2, torque]` under the "book"
/// equations (Sutton & Barto 1998, sec. 11.3; gymnasium's default `book_or_nips = "book"`),
/// evaluated in gymnasium's operation order so that rounding agrees:
///   d1 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos th2) + I1 + I2
///   d2 = m2 (lc2^2 + l1 lc2 cos th2) + I2
///   phi2 = m2 lc2 g cos(th1 + th2 - pi/2)
///   phi1 = -m2 l1 lc2 dth2^2 sin th2 - 2 m2 l1 lc2 dth2 dth1 sin th2
///          + (m1 lc1 + m2 l1) g cos(th1 - pi/2) + phi2
///   ddth2 = (a + d2/d1 phi1 - m2 l1 lc2 dth1^2 sin th2 - phi2) / (m2 lc2^2 + I2 - d2^2/d1)
///   ddth1 = -(d2 ddth2 + phi1) / d1
fn dsdt(s: &[f64; 5]) -> [f64; 5] {
    let (m1, m2, l1) = (LINK_MASS_1, LINK_MASS_2, LINK_LENGTH_1);
    let (lc1, lc2) = (LINK_COM_POS_1, LINK_COM_POS_2);
    let (i1, i2) = (LINK_MOI, LINK_MOI);
    let g = GRAVITY;
    let [theta1, theta2, dtheta1, dtheta2, a] = *s;
    let d1 =
        m1 * (lc1 * lc1) + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * theta2.cos()) + i1 + i2;
    let d2 = m2 * (lc2 * lc2 + l1 * lc2 * theta2.cos()) + i2;
    let phi2 = m2 * lc2 * g * (theta1 + theta2 - PI / 2.0).cos();
    let phi1 = -m2 * l1 * lc2 * numpy_square(dtheta2) * theta2.sin()
        - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * theta2.sin()
        + (m1 * lc1 + m2 * l1) * g * (theta1 - PI / 2.0).cos()
        + phi2;
    let ddtheta2 =
        (a + d2 / d1 * phi1 - m2 * l1 * lc2 * numpy_square(dtheta1) * theta2.sin() - phi2)
            / (m2 * (lc2 * lc2) + i2 - numpy_square(d2) / d1);
    let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    [dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0]
}

/// `y + h k`, elementwise.
fn axpy(y: &[f64; 5], h: f64, k: &[f64; 5]) -> [f64; 5] {
    std::array::from_fn(|i| y[i] + h * k[i])
}

/// One classical Runge-Kutta step of size `dt` from `y0` (gymnasium's `rk4` over the two sample
/// times `[0, dt]`): `y1 = y0 + dt/6 (k1 + 2 k2 + 2 k3 + k4)`, the sum taken left to right.
fn rk4_step(y0: [f64; 5], dt: f64) -> [f64; 5] {
    let dt2 = dt / 2.0;
    let k1 = dsdt(&y0);
    let k2 = dsdt(&axpy(&y0, dt2, &k1));
    let k3 = dsdt(&axpy(&y0, dt2, &k2));
    let k4 = dsdt(&axpy(&y0, dt, &k3));
    let w = dt / 6.0;
    std::array::from_fn(|i| y0[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Wrap `x` into `[m, M]` by whole periods `M - m` (gymnasium's `wrap`: repeated subtraction,
/// not a remainder, so the rounding agrees).
fn wrap(mut x: f64, m: f64, big_m: f64) -> f64 {
    let diff = big_m - m;
    while x > big_m {
        x -= diff;
    }
    while x < m {
        x += diff;
    }
    x
}

/// Clamp `x` to `[m, M]` as Python's `min(max(x, m), M)`.
fn bound(x: f64, m: f64, big_m: f64) -> f64 {
    let lo = if m > x { m } else { x };
    if big_m < lo {
        big_m
    } else {
        lo
    }
}

impl Env for Acrobot {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, obs: &mut [f64]) -> Result<(), EnvError> {
        // np_random.uniform(-0.1, 0.1, size=(4,)).astype(float32): four draws, rounded to f32.
        for i in 0..4 {
            self.state[i] = f64::from(self.rng.uniform(-0.1, 0.1) as f32);
        }
        write_obs_f32(&self.spec, &self.obs_f32(), obs)
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f64]) -> Result<Step, EnvError> {
        let a = discrete_action(&self.spec, action)?;
        self.physics(a);
        write_obs_f32(&self.spec, &self.obs_f32(), obs)?;
        let terminated = self.is_terminal();
        Ok(Step {
            // -1 per step until the tip rises above the bar, 0 on that step.
            reward: if terminated { 0.0 } else { -1.0 },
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
