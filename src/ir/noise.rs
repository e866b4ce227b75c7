//! The hardware noise model (`[noise]` in a train config, `--loss`/`--detector-efficiency`/...
//! on the command line) and the IR pass that writes it into a program as loss channels.
//!
//! Conventions. `loss` is the fraction of a mode's *energy* lost at each application:
//! `loss = 0.05` inserts `LossChannel(T = 0.95)` (Strawberry Fields' energy transmissivity, so
//! `<n> -> T <n>` and `<x> -> sqrt(T) <x>`). With `thermal_n > 0` the loss goes into a thermal
//! bath of that mean photon number: `ThermalLossChannel(T, thermal_n)`. `loss_per` says where:
//!
//! - `gate`: after every gate (the table's `Gate` and `Decomposition` operations), one channel
//!   on each mode the gate acts on;
//! - `layer`: after every *layer*, one channel on every mode of the circuit. A layer is one
//!   iteration of the outermost loop, or one expansion of a `def` called at top level (the
//!   ops sharing their outermost group, see [`crate::ir::Group`]); a circuit with neither is
//!   one layer, so it gets one channel per mode at its end.
//!
//! `detector_efficiency = eta < 1` puts `LossChannel(eta)` (a detector's inefficiency is loss
//! into the vacuum, never thermal) at the end of the circuit on every mode an output observes.
//! Channels written in the file are kept as they are. `shots` does not touch the program: it
//! is read by whoever evaluates it (`0`: exact expectations). Every inserted op carries an
//! [`Inserted`] mark naming what put it there and the op it follows, for printing and drawing.

use crate::ir::expr::visit_leaves;
use crate::ir::program::{Arg, Expr, Op, Program, Value};
pub use crate::ir::program::{Cause, Inserted};
use crate::sema::gates::{lookup, OpKind};
use serde::{Deserialize, Serialize};

/// Where the propagation loss is applied.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LossPer {
    /// After every gate, on the gate's modes.
    Gate,
    /// After every layer (outermost loop iteration or top-level `def` expansion), on all modes.
    #[default]
    Layer,
}

/// The hardware model: loss, detector efficiency, bath temperature and shots per estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseModel {
    /// Fraction of the energy lost per application, in `[0, 1]` (0: no loss channels).
    pub loss: f64,
    /// Where `loss` is applied.
    pub loss_per: LossPer,
    /// Detector efficiency in `[0, 1]` (1: ideal detectors, no channel).
    pub detector_efficiency: f64,
    /// Mean photon number of the loss bath (0: pure loss).
    pub thermal_n: f64,
    /// Measurement outcomes per output estimate (0: the exact expectation).
    pub shots: usize,
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel {
            loss: 0.0,
            loss_per: LossPer::Layer,
            detector_efficiency: 1.0,
            thermal_n: 0.0,
            shots: 0,
        }
    }
}

/// A noise setting out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoiseError {
    #[error("noise: {name} = {value} is out of range: {why}")]
    Range {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("noise: shots = 1 cannot estimate a variance; use 0 (exact) or at least 2")]
    OneShot,
}

impl NoiseModel {
    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), NoiseError> {
        let in_unit = |name, value: f64| {
            if (0.0..=1.0).contains(&value) {
                Ok(())
            } else {
                Err(NoiseError::Range {
                    name,
                    value,
                    why: "expected a number in [0, 1]",
                })
            }
        };
        in_unit("loss", self.loss)?;
        in_unit("detector_efficiency", self.detector_efficiency)?;
        if !(self.thermal_n >= 0.0 && self.thermal_n.is_finite()) {
            return Err(NoiseError::Range {
                name: "thermal_n",
                value: self.thermal_n,
                why: "expected a finite number >= 0",
            });
        }
        if self.shots == 1 {
            return Err(NoiseError::OneShot);
        }
        Ok(())
    }

    /// True when [`apply`] inserts no channel.
    pub fn is_noiseless(&self) -> bool {
        self.loss == 0.0 && self.detector_efficiency == 1.0
    }
}

/// `program` with the model's channels inserted (see the module docs); the program itself when
/// the model inserts none.
pub fn apply(program: &Program, model: &NoiseModel) -> Result<Program, NoiseError> {
    model.validate()?;
    let mut out = program.clone();
    if model.is_noiseless() {
        return Ok(out);
    }
    out.ops.clear();
    let t = 1.0 - model.loss;
    let channel = |template: &Op, mode: usize, cause: Cause, after: Option<usize>| {
        let (name, args) = if model.thermal_n > 0.0 && cause != Cause::Detector {
            ("ThermalLossChannel", vec![float(t), float(model.thermal_n)])
        } else if cause == Cause::Detector {
            ("LossChannel", vec![float(model.detector_efficiency)])
        } else {
            ("LossChannel", vec![float(t)])
        };
        Op {
            name: name.to_string(),
            args,
            kwargs: Vec::new(),
            modes: vec![mode],
            has_parens: true,
            span: template.span,
            groups: template.groups.clone(),
            inserted: Some(Inserted { cause, after }),
        }
    };
    let all_modes = 0..program.modes;
    let n = program.ops.len();
    let any_group = program.ops.iter().any(|o| !o.groups.is_empty());
    // Index in `out` of each op of `program`.
    let mut placed = Vec::with_capacity(n);
    for (i, op) in program.ops.iter().enumerate() {
        placed.push(out.ops.len());
        out.ops.push(op.clone());
        let at = Some(placed[i]);
        if model.loss == 0.0 || op.inserted.is_some() {
            continue;
        }
        match model.loss_per {
            LossPer::Gate => {
                if is_gate(op) {
                    for &m in &op.modes {
                        out.ops.push(channel(op, m, Cause::GateLoss, at));
                    }
                }
            }
            LossPer::Layer => {
                let outer = op.groups.first().map(|g| g.id);
                let next_outer = program.ops.get(i + 1).and_then(|o| o.groups.first());
                let layer_ends = match outer {
                    Some(id) => next_outer.map(|g| g.id) != Some(id),
                    None => !any_group && i + 1 == n,
                };
                if layer_ends {
                    for m in all_modes.clone() {
                        out.ops.push(channel(op, m, Cause::LayerLoss, at));
                    }
                }
            }
        }
    }
    if model.detector_efficiency < 1.0 {
        for m in observed_modes(program) {
            let last = out.ops.iter().rposition(|o| o.modes.contains(&m));
            let template = Op {
                name: String::new(),
                args: Vec::new(),
                kwargs: Vec::new(),
                modes: Vec::new(),
                has_parens: true,
                span: program.outputs.first().map(|o| o.span).unwrap_or_default(),
                groups: Vec::new(),
                inserted: None,
            };
            out.ops.push(channel(&template, m, Cause::Detector, last));
        }
    }
    Ok(out)
}

/// An operation that noise follows when `loss_per = gate`: a gate or a decomposition (an
/// interferometer, a Gaussian transform), not a preparation, channel or measurement.
fn is_gate(op: &Op) -> bool {
    lookup(&op.name).is_some_and(|s| matches!(s.kind, OpKind::Gate | OpKind::Decomposition))
}

/// The modes the outputs' observables read, ascending (`norm()` reads none).
pub fn observed_modes(program: &Program) -> Vec<usize> {
    use crate::ir::program::ObservableKind as K;
    let mut seen = vec![false; program.modes];
    for o in &program.outputs {
        for e in &o.elements {
            visit_leaves(e, &mut |leaf| {
                if let Expr::Observable(obs) = leaf {
                    let m = match obs.kind {
                        K::X(m) | K::P(m) | K::N(m) | K::Quad(m, _) => Some(m),
                        K::Norm => None,
                    };
                    if let Some(s) = m.and_then(|m| seen.get_mut(m)) {
                        *s = true;
                    }
                }
            });
        }
    }
    (0..program.modes).filter(|&m| seen[m]).collect()
}

fn float(x: f64) -> Arg {
    Arg::Value(Value::Float(x))
}
