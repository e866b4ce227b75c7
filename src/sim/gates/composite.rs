//! Gates SF 0.23's Fock backend runs as decompositions into primitive gates (so truncation
//! acts on every factor, and we match SF only by decomposing the same way):
//! * Xgate(x) = Dgate(x / sqrt(2 hbar), 0) = Dgate(x/2, 0) (hbar = 2)
//! * Zgate(p) = Dgate(p/2, pi/2)
//! * Fouriergate = Rgate(pi/2)
//! * Pgate(s): t = s/2, r = acosh(sqrt(1 + t^2)), theta = atan(t),
//!   phi = -sign(t) pi/2 - theta; Sgate(r, phi) then Rgate(theta)
//! * CXgate(s): r = asinh(-s/2), theta = atan2(-sech r, -tanh r)/2;
//!   BSgate(theta, 0) | (0,1), Sgate(r, 0) | 0, Sgate(-r, 0) | 1, BSgate(theta + pi/2, 0) | (0,1)
//! * CZgate(s): Rgate(-pi/2) | 1, CXgate(s), Rgate(pi/2) | 1
//!
//! Each step carries the derivative of its gate's parameters with respect to the composite's
//! single real parameter (chain rule for the reverse pass). Pgate's r = |asinh(s/2)| is not
//! differentiable at s = 0; there we report the one-sided (s -> 0+) derivative.

use crate::sim::run::Gate;
use std::f64::consts::{FRAC_PI_2, PI};

/// One primitive step: the gate, the modes it acts on as indices into the composite's mode
/// list, and `dparams[k]` = d(gate param k)/d(composite param).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub gate: Gate,
    pub modes: [usize; 2],
    pub dparams: [f64; 2],
}

/// Up to 6 steps, no allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decomp {
    pub steps: [Step; 6],
    pub len: usize,
}

impl Decomp {
    pub fn as_slice(&self) -> &[Step] {
        &self.steps[..self.len]
    }

    fn new(list: &[Step]) -> Decomp {
        let pad = Step {
            gate: Gate::Rgate { phi: 0.0 },
            modes: [0, 0],
            dparams: [0.0; 2],
        };
        let mut steps = [pad; 6];
        steps[..list.len()].copy_from_slice(list);
        Decomp {
            steps,
            len: list.len(),
        }
    }
}

fn st(gate: Gate, m: usize, d: [f64; 2]) -> Step {
    Step {
        gate,
        modes: [m, 0],
        dparams: d,
    }
}

fn st2(gate: Gate, d: [f64; 2]) -> Step {
    Step {
        gate,
        modes: [0, 1],
        dparams: d,
    }
}

/// Number of modes of a composite gate, or None if `name` is not one.
pub fn num_modes(name: &str) -> Option<usize> {
    match name {
        "Xgate" | "Zgate" | "Pgate" | "Fouriergate" | "Fourier" => Some(1),
        "CXgate" | "CZgate" => Some(2),
        _ => None,
    }
}

/// Decompose a composite gate with parameter `s` (ignored by Fouriergate).
pub fn decompose(name: &str, s: f64) -> Option<Decomp> {
    Some(match name {
        "Xgate" => Decomp::new(&[st(
            Gate::Dgate {
                r: s / 2.0,
                phi: 0.0,
            },
            0,
            [0.5, 0.0],
        )]),
        "Zgate" => Decomp::new(&[st(
            Gate::Dgate {
                r: s / 2.0,
                phi: FRAC_PI_2,
            },
            0,
            [0.5, 0.0],
        )]),
        "Fouriergate" | "Fourier" => {
            Decomp::new(&[st(Gate::Rgate { phi: FRAC_PI_2 }, 0, [0.0; 2])])
        }
        "Pgate" => {
            let t = s / 2.0;
            let r = (1.0 + t * t).sqrt().acosh();
            let theta = t.atan();
            let sign = if t > 0.0 {
                1.0
            } else if t < 0.0 {
                -1.0
            } else {
                0.0
            };
            let phi = -FRAC_PI_2 * sign - theta;
            let dtheta = 0.5 / (1.0 + t * t);
            // r = |asinh(t)|: dr/ds = sign(t) / (2 sqrt(1 + t^2)) (one-sided at 0).
            let dr = if t < 0.0 { -1.0 } else { 1.0 } * 0.5 / (1.0 + t * t).sqrt();
            Decomp::new(&[
                st(Gate::Sgate { r, phi }, 0, [dr, -dtheta]),
                st(Gate::Rgate { phi: theta }, 0, [dtheta, 0.0]),
            ])
        }
        "CXgate" => Decomp::new(&cx_steps(s, [0, 1])),
        "CZgate" => {
            let cx = cx_steps(s, [0, 1]);
            let mut v = vec![st(Gate::Rgate { phi: -FRAC_PI_2 }, 1, [0.0; 2])];
            v.extend_from_slice(&cx);
            v.push(st(Gate::Rgate { phi: FRAC_PI_2 }, 1, [0.0; 2]));
            Decomp::new(&v)
        }
        _ => return None,
    })
}

fn cx_steps(s: f64, _m: [usize; 2]) -> [Step; 4] {
    let r = (-s / 2.0).asinh();
    let sech = 1.0 / r.cosh();
    let theta = 0.5 * (-sech).atan2(-r.tanh());
    let dr = -0.5 / (1.0 + s * s / 4.0).sqrt();
    // d atan2(y, x)/dr with y = -sech r, x = -tanh r: (x y' - y x') / (x^2 + y^2) = -sech r.
    let dtheta = 0.5 * (-sech) * dr;
    [
        st2(Gate::BSgate { theta, phi: 0.0 }, [dtheta, 0.0]),
        st(Gate::Sgate { r, phi: 0.0 }, 0, [dr, 0.0]),
        st(Gate::Sgate { r: -r, phi: 0.0 }, 1, [-dr, 0.0]),
        st2(
            Gate::BSgate {
                theta: theta + PI / 2.0,
                phi: 0.0,
            },
            [dtheta, 0.0],
        ),
    ]
}
