//! The reference simulator's numeric operations: [`Gate`] (a registered primitive with
//! numeric arguments, and the [`Structure`] its matrix is stored in) and [`Prep`] (a pure
//! one-mode preparation), each built from an op name with the gate table's parameters and
//! defaults.

use super::catalogue;
use super::def::{Form, GateDef};
use super::passive::{self, W2};
use super::{dgate, sgate, SectorKind, ZERO};
use crate::sema::gates::{self as gates_table, DefaultValue, GateSpec, OpKind};
use crate::sim::SimError;
use num_complex::Complex64 as C;

/// `get(i)`: the `i`-th numeric parameter of an op of row `spec` given as `p`, or the row's
/// default; refuses more parameters than the row has.
pub(crate) fn numeric_params<'a>(
    spec: &'static GateSpec,
    p: &'a [f64],
) -> Result<impl Fn(usize) -> Result<f64, SimError> + 'a, SimError> {
    if p.len() > spec.params.len() {
        return Err(SimError::BadOp(format!(
            "{}: takes at most {} parameters, got {}",
            spec.name,
            spec.params.len(),
            p.len()
        )));
    }
    Ok(move |i: usize| {
        let default = spec.params.get(i).and_then(|q| match q.default {
            Some(DefaultValue::Real(x)) => Some(x),
            Some(DefaultValue::Int(n)) => Some(n as f64),
            _ => None,
        });
        p.get(i)
            .copied()
            .or(default)
            .ok_or_else(|| SimError::BadOp(format!("{}: missing parameter {}", spec.name, i + 1)))
    })
}

/// The most real arguments a [`Gate`] holds (a [`passive::PASSIVE2`]'s eight).
pub const MAX_ARGS: usize = 8;

/// A primitive gate with numeric arguments in SF 0.23 argument order: a registered
/// [`GateDef`] ([`super::catalogue`]) and its arguments, which its builder turns into a
/// matrix ([`crate::sim::Simulator::matrix`]).
#[derive(Clone, Copy)]
pub struct Gate {
    def: &'static GateDef,
    args: [f64; MAX_ARGS],
    len: usize,
}

/// `Name[args..]`: what a failing test names.
impl std::fmt::Debug for Gate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}{:?}", self.def.name, self.args())
    }
}

impl PartialEq for Gate {
    fn eq(&self, other: &Gate) -> bool {
        self.def.name == other.def.name && self.args() == other.args()
    }
}

/// How a gate's matrix is stored (and so which `apply_*` runs it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Structure {
    /// `cutoff` diagonal entries.
    Diagonal,
    /// `cutoff x cutoff` row-major.
    Dense1,
    /// Sector data over a [`SectorTable`](super::SectorTable) of this kind.
    Sectors(SectorKind),
}

impl Gate {
    /// Build from an op name (SF spelling or alias) and its numeric parameters in the gate
    /// table's order; the table's defaults ([`crate::sema::gates`]) fill omitted trailing
    /// parameters. Refuses an op with no registered unitary primitive.
    pub fn from_name(name: &str, p: &[f64]) -> Result<Gate, SimError> {
        let unsupported = || SimError::Unsupported(name.to_string());
        let spec = gates_table::lookup(name)
            .filter(|s| s.kind == OpKind::Gate)
            .ok_or_else(unsupported)?;
        let def = catalogue::lookup(spec.name)
            .filter(|d| !d.preparation && Structure::of(d.form).is_some())
            .ok_or_else(unsupported)?;
        if spec.params.len() > MAX_ARGS {
            return Err(unsupported());
        }
        let get = numeric_params(spec, p)?;
        let mut args = [0.0; MAX_ARGS];
        for (i, a) in args.iter_mut().enumerate().take(spec.params.len()) {
            *a = get(i)?;
        }
        Ok(Gate {
            def,
            args,
            len: spec.params.len(),
        })
    }

    /// The gate `def` with arguments `args` (a decomposition's factor). Panics when `def` is
    /// not a unitary primitive or takes more than [`MAX_ARGS`] arguments: a programming
    /// error, never input.
    pub fn new(def: &'static GateDef, args: &[f64]) -> Gate {
        assert!(
            Structure::of(def.form).is_some() && args.len() <= MAX_ARGS,
            "{}: not a unitary primitive with at most {MAX_ARGS} arguments",
            def.name
        );
        let mut a = [0.0; MAX_ARGS];
        a[..args.len()].copy_from_slice(args);
        Gate {
            def,
            args: a,
            len: args.len(),
        }
    }

    /// The constant passive two-mode gate with mode matrix `w`.
    pub fn passive2(w: &W2) -> Gate {
        Gate::new(&passive::PASSIVE2, &passive::args_from_w(w))
    }

    /// The registered definition.
    pub fn def(&self) -> &'static GateDef {
        self.def
    }

    /// The gate table's canonical name.
    pub fn name(&self) -> &'static str {
        self.def.name
    }

    /// The real arguments in SF order.
    pub fn args(&self) -> &[f64] {
        &self.args[..self.len]
    }

    /// The same gate with other arguments (as many).
    pub fn with_args(&self, args: &[f64]) -> Gate {
        assert_eq!(args.len(), self.len, "{}: argument count", self.def.name);
        Gate::new(self.def, args)
    }

    /// Number of modes the gate acts on.
    pub fn num_modes(&self) -> usize {
        self.def.form.modes()
    }

    pub fn structure(&self) -> Structure {
        Structure::of(self.def.form).unwrap_or(Structure::Dense1)
    }
}

impl Structure {
    /// The storage of a unitary primitive of form `f`; `None` for the executor's channels and
    /// joint gates.
    pub fn of(f: Form) -> Option<Structure> {
        match f {
            Form::Dense => Some(Structure::Dense1),
            Form::Diag => Some(Structure::Diagonal),
            Form::SectorSum => Some(Structure::Sectors(SectorKind::Sum)),
            Form::SectorDiff => Some(Structure::Sectors(SectorKind::Diff)),
            Form::Channel | Form::Joint => None,
        }
    }
}

/// A pure one-mode state preparation (SF 0.23 argument order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Prep {
    Vacuum,
    /// `D(r e^{i phi})|0>`.
    Coherent {
        r: f64,
        phi: f64,
    },
    /// `S(r e^{i phi})|0>`.
    Squeezed {
        r: f64,
        phi: f64,
    },
    /// `D(r_d e^{i phi_d}) S(r_s e^{i phi_s})|0>`.
    DisplacedSqueezed {
        r_d: f64,
        phi_d: f64,
        r_s: f64,
        phi_s: f64,
    },
    /// `|n>` (n < cutoff).
    Fock {
        n: usize,
    },
}

impl Prep {
    /// From an op name (or alias) and numeric parameters in the gate table's order, its
    /// defaults for omitted trailing ones; `None` for an op that is not a pure preparation.
    pub fn from_name(name: &str, p: &[f64]) -> Result<Option<Prep>, SimError> {
        let Some(spec) = gates_table::lookup(name).filter(|s| s.kind == OpKind::Preparation) else {
            return Ok(None);
        };
        let get = numeric_params(spec, p)?;
        Ok(Some(match spec.name {
            "Vacuum" => Prep::Vacuum,
            "Coherent" => Prep::Coherent {
                r: get(0)?,
                phi: get(1)?,
            },
            "Squeezed" => Prep::Squeezed {
                r: get(0)?,
                phi: get(1)?,
            },
            "DisplacedSqueezed" => Prep::DisplacedSqueezed {
                r_d: get(0)?,
                phi_d: get(1)?,
                r_s: get(2)?,
                phi_s: get(3)?,
            },
            "Fock" => {
                let n = get(0)?;
                if n < 0.0 || n.fract() != 0.0 {
                    return Err(SimError::BadOp(format!(
                        "Fock: photon number must be a non-negative integer, got {n}"
                    )));
                }
                Prep::Fock { n: n as usize }
            }
            _ => return Ok(None),
        }))
    }

    /// The one-mode ket `out[n] = <n|prep>` at `cutoff` (exact amplitudes, unnormalised by
    /// truncation). Errors for a Fock state beyond the cutoff.
    pub fn ket(&self, cutoff: usize, out: &mut [C]) -> Result<(), SimError> {
        let c = cutoff;
        assert_eq!(out.len(), c);
        let mut m = vec![ZERO; c * c];
        let col0 = |m: &[C], out: &mut [C]| {
            for n in 0..c {
                out[n] = m[n * c];
            }
        };
        match *self {
            Prep::Vacuum => {
                out.fill(ZERO);
                out[0] = C::new(1.0, 0.0);
            }
            Prep::Coherent { r, phi } => {
                dgate::matrix(r, phi, c, &mut m);
                col0(&m, out);
            }
            Prep::Squeezed { r, phi } => {
                sgate::matrix(r, phi, c, &mut m);
                col0(&m, out);
            }
            Prep::DisplacedSqueezed {
                r_d,
                phi_d,
                r_s,
                phi_s,
            } => {
                // The exact amplitudes, truncated once (not D applied to the truncated S|0>).
                super::displaced_squeezed::ket(r_d, phi_d, r_s, phi_s, out);
            }
            Prep::Fock { n } => {
                if n >= c {
                    return Err(SimError::BadOp(format!(
                        "Fock({n}) needs cutoff > {n}, cutoff is {c}"
                    )));
                }
                out.fill(ZERO);
                out[n] = C::new(1.0, 0.0);
            }
        }
        Ok(())
    }
}
