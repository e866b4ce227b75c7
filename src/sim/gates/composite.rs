//! The composite gates, each decomposed once into primitive gates as SF 0.23's Fock backend
//! does (so truncation acts on every factor, and we match SF only by decomposing the same way).
//! A decomposition is written over [`Arith`]: the executor builds it on its tape
//! (`exec::decompose`, so gradients flow through it), the reference simulator evaluates it on
//! dual numbers ([`decompose`], each step with the derivatives of its gate's parameters).
//! * Xgate(x) = Dgate(x / sqrt(2 hbar), 0) = Dgate(x/2, 0) (hbar = 2)
//! * Zgate(p) = Dgate(p/2, pi/2)
//! * Fouriergate = Rgate(pi/2)
//! * Pgate(s): t = s/2, r = acosh(sqrt(1 + t^2)) = |asinh t|, theta = atan(t),
//!   phi = -sign(t) pi/2 - theta; Sgate(r, phi) then Rgate(theta)
//! * CXgate(s): r = asinh(-s/2), theta = atan2(-sech r, -tanh r)/2;
//!   BSgate(theta, 0) | (0,1), Sgate(r, 0) | 0, Sgate(-r, 0) | 1, BSgate(theta + pi/2, 0) | (0,1)
//! * CZgate(s): Rgate(-pi/2) | 1, CXgate(s), Rgate(pi/2) | 1
//!
//! Pgate's r = |asinh(s/2)| is not differentiable at s = 0; there the derivative is the
//! tape's `d|x|/dx = sign(x) = 0`.

use super::gate::{numeric_params, Gate};
use crate::ir::program::Func;
use crate::ir::tape::{self, Binary, Node, NodeId, Tape};
use crate::sema::gates::{self as gates_table, ModeCount};
use crate::sim::SimError;
use std::f64::consts::{FRAC_PI_2, PI};

/// A value in the arithmetic a decomposition is written in: a handle that the [`Arith`]
/// implementation owns (a tape node, a dual number's index).
pub type Val = NodeId;

/// The arithmetic a decomposition is written in: the operations of the executor's tape.
pub trait Arith {
    fn constant(&mut self, x: f64) -> Val;
    fn binary(&mut self, op: Binary, a: Val, b: Val) -> Val;
    fn neg(&mut self, a: Val) -> Val;
    fn func1(&mut self, f: Func, a: Val) -> Val;
    fn func2(&mut self, f: Func, a: Val, b: Val) -> Val;
}

/// The executor's tape: every step of a decomposition is a node.
impl Arith for Tape {
    fn constant(&mut self, x: f64) -> Val {
        Tape::constant(self, x)
    }
    fn binary(&mut self, op: Binary, a: Val, b: Val) -> Val {
        self.push(Node::Binary(op, a, b))
    }
    fn neg(&mut self, a: Val) -> Val {
        self.push(Node::Neg(a))
    }
    fn func1(&mut self, f: Func, a: Val) -> Val {
        self.push(Node::Func1(f, a))
    }
    fn func2(&mut self, f: Func, a: Val, b: Val) -> Val {
        self.push(Node::Func2(f, a, b))
    }
}

/// Dual numbers `(value, d value / d s)` of one parameter `s`, with the tape's own values
/// ([`Func::apply_real`]) and derivatives ([`tape::func1_deriv`], [`tape::func2_deriv`]), so
/// that the simulator's numbers are the executor's.
#[derive(Default)]
struct Duals(Vec<(f64, f64)>);

impl Duals {
    fn put(&mut self, v: (f64, f64)) -> Val {
        self.0.push(v);
        (self.0.len() - 1) as Val
    }
    fn get(&self, a: Val) -> (f64, f64) {
        self.0[a as usize]
    }
}

impl Arith for Duals {
    fn constant(&mut self, x: f64) -> Val {
        self.put((x, 0.0))
    }
    fn binary(&mut self, op: Binary, a: Val, b: Val) -> Val {
        let ((x, dx), (y, dy)) = (self.get(a), self.get(b));
        self.put(match op {
            Binary::Add => (x + y, dx + dy),
            Binary::Sub => (x - y, dx - dy),
            Binary::Mul => (x * y, dx * y + x * dy),
            Binary::Div => (x / y, dx / y - x * dy / (y * y)),
        })
    }
    fn neg(&mut self, a: Val) -> Val {
        let (x, dx) = self.get(a);
        self.put((-x, -dx))
    }
    fn func1(&mut self, f: Func, a: Val) -> Val {
        let (x, dx) = self.get(a);
        let y = f.apply_real(&[x]);
        // A constant argument has no derivative, whatever f' is there (sign(0) times inf).
        let d = if dx == 0.0 {
            0.0
        } else {
            tape::func1_deriv(f, x, y) * dx
        };
        self.put((y, d))
    }
    fn func2(&mut self, f: Func, a: Val, b: Val) -> Val {
        let ((x, dx), (y, dy)) = (self.get(a), self.get(b));
        let z = f.apply_real(&[x, y]);
        let (fx, fy) = tape::func2_deriv(f, x, y, z);
        self.put((z, fx * dx + fy * dy))
    }
}

/// One primitive factor of a decomposition: a primitive gate's name (as in the gate table),
/// its arguments, and the modes it acts on as indices into the composite's mode list.
#[derive(Clone, Debug, PartialEq)]
pub struct Factor {
    pub gate: &'static str,
    pub args: Vec<Val>,
    pub modes: Vec<usize>,
}

fn factor(gate: &'static str, args: &[Val], modes: &[usize]) -> Factor {
    Factor {
        gate,
        args: args.to_vec(),
        modes: modes.to_vec(),
    }
}

/// `expand(arith, params)`: the factors of a composite whose real parameters (in the gate
/// table's order, defaults filled) are `params`.
pub type Expand = fn(&mut dyn Arith, &[Val]) -> Vec<Factor>;

/// One composite gate: its gate-table row (which holds its parameters, defaults and mode
/// count) and its decomposition.
pub struct Composite {
    /// Canonical name, as in the gate table.
    pub name: &'static str,
    pub expand: Expand,
}

/// Every composite gate.
pub static COMPOSITES: &[Composite] = &[
    Composite {
        name: "Xgate",
        expand: |a, p| displacement(a, p[0], 0.0),
    },
    Composite {
        name: "Zgate",
        expand: |a, p| displacement(a, p[0], FRAC_PI_2),
    },
    Composite {
        name: "Fouriergate",
        expand: |a, _| {
            let t = a.constant(FRAC_PI_2);
            vec![factor("Rgate", &[t], &[0])]
        },
    },
    Composite {
        name: "Pgate",
        expand: pgate,
    },
    Composite {
        name: "CXgate",
        expand: |a, p| cxgate(a, p[0]),
    },
    Composite {
        name: "CZgate",
        expand: |a, p| {
            let mut v = cxgate(a, p[0]);
            let m = a.constant(-FRAC_PI_2);
            v.insert(0, factor("Rgate", &[m], &[1]));
            let q = a.constant(FRAC_PI_2);
            v.push(factor("Rgate", &[q], &[1]));
            v
        },
    },
];

/// Xgate(x) and Zgate(p): Dgate(x / sqrt(2 hbar), phi) with hbar = 2.
fn displacement(a: &mut dyn Arith, s: Val, phi: f64) -> Vec<Factor> {
    let half = a.constant(0.5);
    let r = a.binary(Binary::Mul, s, half);
    let phi = a.constant(phi);
    vec![factor("Dgate", &[r, phi], &[0])]
}

/// Pgate(s): t = s/2, r = |asinh t|, theta = atan t, phi = -sign(t) pi/2 - theta.
fn pgate(a: &mut dyn Arith, p: &[Val]) -> Vec<Factor> {
    let half = a.constant(0.5);
    let t = a.binary(Binary::Mul, p[0], half);
    let ash = a.func1(Func::Arcsinh, t);
    let r = a.func1(Func::Abs, ash);
    let theta = a.func1(Func::Arctan, t);
    let sg = a.func1(Func::Sign, t);
    let mhp = a.constant(-FRAC_PI_2);
    let sp = a.binary(Binary::Mul, sg, mhp);
    let phi = a.binary(Binary::Sub, sp, theta);
    vec![
        factor("Sgate", &[r, phi], &[0]),
        factor("Rgate", &[theta], &[0]),
    ]
}

/// CXgate(s): r = asinh(-s/2), theta = atan2(-sech r, -tanh r) / 2;
/// BS(theta, 0), S(r, 0) | a, S(-r, 0) | b, BS(theta + pi/2, 0).
fn cxgate(a: &mut dyn Arith, s: Val) -> Vec<Factor> {
    let mh = a.constant(-0.5);
    let x = a.binary(Binary::Mul, s, mh);
    let r = a.func1(Func::Arcsinh, x);
    let ch = a.func1(Func::Cosh, r);
    let one = a.constant(-1.0);
    let msech = a.binary(Binary::Div, one, ch);
    let th = a.func1(Func::Tanh, r);
    let mth = a.neg(th);
    let at = a.func2(Func::Atan2, msech, mth);
    let theta = a.binary(Binary::Mul, at, mh);
    let theta = a.neg(theta); // 0.5 * atan2(..)
    let hp = a.constant(PI / 2.0);
    let theta2 = a.binary(Binary::Add, theta, hp);
    let zero = a.constant(0.0);
    let mr = a.neg(r);
    vec![
        factor("BSgate", &[theta, zero], &[0, 1]),
        factor("Sgate", &[r, zero], &[0]),
        factor("Sgate", &[mr, zero], &[1]),
        factor("BSgate", &[theta2, zero], &[0, 1]),
    ]
}

/// The composite called `name` (canonical or alias) and its gate-table row, if it is one.
pub fn lookup(name: &str) -> Option<(&'static Composite, &'static gates_table::GateSpec)> {
    let spec = gates_table::lookup(name)?;
    COMPOSITES
        .iter()
        .find(|c| c.name == spec.name)
        .map(|c| (c, spec))
}

/// Number of modes of a composite gate, or None if `name` is not one.
pub fn num_modes(name: &str) -> Option<usize> {
    lookup(name).map(|(_, spec)| match spec.modes {
        ModeCount::Exactly(n) | ModeCount::AtLeast(n) => n,
    })
}

/// One primitive step for the simulator: the gate, the modes it acts on as indices into the
/// composite's mode list, and `dparams[k]` = d(gate param k)/d(composite's first param).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub gate: Gate,
    pub modes: [usize; 2],
    pub dparams: [f64; 2],
}

/// A composite's steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Decomp(Vec<Step>);

impl Decomp {
    pub fn as_slice(&self) -> &[Step] {
        &self.0
    }
}

/// Decompose the composite `name` with numeric parameters `params` (the gate table's
/// defaults fill omitted ones), the derivatives taken with respect to the first;
/// `Ok(None)` when `name` is not a composite.
pub fn decompose(name: &str, params: &[f64]) -> Result<Option<Decomp>, SimError> {
    let Some((comp, spec)) = lookup(name) else {
        return Ok(None);
    };
    let get = numeric_params(spec, params)?;
    let mut duals = Duals::default();
    let mut args = Vec::with_capacity(spec.params.len());
    for i in 0..spec.params.len() {
        let d = if i == 0 { 1.0 } else { 0.0 };
        args.push(duals.put((get(i)?, d)));
    }
    let factors = (comp.expand)(&mut duals, &args);
    let mut steps = Vec::with_capacity(factors.len());
    for f in factors {
        let values: Vec<f64> = f.args.iter().map(|&v| duals.get(v).0).collect();
        let mut dparams = [0.0; 2];
        for (d, &v) in dparams.iter_mut().zip(&f.args) {
            *d = duals.get(v).1;
        }
        let mut modes = [0; 2];
        modes[..f.modes.len()].copy_from_slice(&f.modes);
        steps.push(Step {
            gate: Gate::from_name(f.gate, &values)?,
            modes,
            dparams,
        });
    }
    Ok(Some(Decomp(steps)))
}
