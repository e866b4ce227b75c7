//! Which channels of a program act last on their mode, and whether what is left needs a
//! density matrix: a `LossChannel` / `ThermalLossChannel` with constant arguments after which
//! only such channels act on its mode can be applied to the pure state's moments (the
//! executor's moment maps, `exec::moments`), so it does not make the state mixed; any other
//! channel the simulator runs, and a mixed preparation, does. `cvc check` sizes the state with
//! this (E0270) before anything is compiled.

use crate::ir::program::{Arg, Expr, ObservableKind, Op, Program, Stat, Value};
use crate::sema::gates::{self as table, OpKind};

/// The trailing channels of a program.
#[derive(Clone, Debug, PartialEq)]
pub struct TrailingChannels {
    /// Per op: it is a trailing channel.
    pub peeled: Vec<bool>,
    /// Per mode, its trailing channels `(T, n_th)`, latest first.
    pub per_mode: Vec<Vec<(f64, f64)>>,
}

/// Every constant `LossChannel` / `ThermalLossChannel` after which only such channels act on
/// its mode (a thermal one only where the mode's outputs do not include `var(N)`, whose map
/// after a thermal bath is not available).
pub fn trailing_channels(program: &Program) -> TrailingChannels {
    let modes = program.modes.max(1);
    let var_n = var_n_modes(program);
    let mut open = vec![true; modes];
    let mut peeled = vec![false; program.ops.len()];
    let mut per_mode: Vec<Vec<(f64, f64)>> = vec![Vec::new(); modes];
    for (i, op) in program.ops.iter().enumerate().rev() {
        if let (Some((t, n_th)), Some(&m)) = (constant_channel(op), op.modes.first()) {
            let allowed = n_th == 0.0 || !var_n.get(m).copied().unwrap_or(false);
            if m < modes && open[m] && allowed {
                peeled[i] = true;
                per_mode[m].push((t, n_th));
                continue;
            }
        }
        for &m in &op.modes {
            if m < modes {
                open[m] = false;
            }
        }
    }
    TrailingChannels { peeled, per_mode }
}

/// The first op, other than the trailing channels `peeled` marks, that makes the simulated
/// state a density matrix: a channel the simulator runs (the gate table's simulated channels)
/// or a mixed preparation (`Thermal`, `DensityMatrix`). A `Gaussian` preparation with a mixed
/// covariance also does; only compiling finds that (`cvc check --simulate`).
pub fn density_matrix_op<'a>(program: &'a Program, peeled: &[bool]) -> Option<&'a Op> {
    program
        .ops
        .iter()
        .enumerate()
        .filter(|(i, _)| !peeled.get(*i).copied().unwrap_or(false))
        .map(|(_, op)| op)
        .find(|op| {
            matches!(op.name.as_str(), "Thermal" | "DensityMatrix")
                || table::lookup(&op.name).is_some_and(|g| g.kind == OpKind::Channel && g.simulated)
        })
}

/// `(T, n_th)` of a channel op whose arguments are constants, `None` for anything else.
fn constant_channel(op: &Op) -> Option<(f64, f64)> {
    if !op.kwargs.is_empty() || op.modes.len() != 1 {
        return None;
    }
    let num = |a: &Arg| match a {
        Arg::Value(Value::Float(x)) => Some(*x),
        Arg::Value(Value::Int(i)) => Some(*i as f64),
        Arg::Expr(Expr::Const(x)) => Some(*x),
        _ => None,
    };
    let (t, n_th) = match (op.name.as_str(), op.args.as_slice()) {
        ("LossChannel", [t]) => (num(t)?, 0.0),
        ("ThermalLossChannel", [t, n]) => (num(t)?, num(n)?),
        _ => return None,
    };
    ((0.0..=1.0).contains(&t) && n_th >= 0.0 && n_th.is_finite()).then_some((t, n_th))
}

/// Modes whose outputs include the variance of the photon number (which has no map after a
/// thermal bath).
fn var_n_modes(program: &Program) -> Vec<bool> {
    let mut out = vec![false; program.modes];
    for o in &program.outputs {
        for e in &o.elements {
            crate::ir::expr::visit_leaves(e, &mut |leaf| {
                if let Expr::Observable(obs) = leaf {
                    if let (Stat::Var, ObservableKind::N(m)) = (obs.stat, obs.kind) {
                        if let Some(v) = out.get_mut(m) {
                            *v = true;
                        }
                    }
                }
            });
        }
    }
    out
}
