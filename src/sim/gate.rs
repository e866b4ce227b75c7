//! The reference simulator's numeric operations: [`Gate`] (a primitive gate with numeric
//! parameters, and the [`Structure`] its matrix is stored in) and [`Prep`] (a pure one-mode
//! preparation), each built from an op name with the gate table's parameters and defaults.

use super::gates::{dgate, passive, sgate, SectorKind, ZERO};
use super::SimError;
use crate::sema::gates::{self as gates_table, DefaultValue, GateSpec, OpKind};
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

/// A gate with numeric parameters in SF 0.23 argument order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gate {
    Dgate {
        r: f64,
        phi: f64,
    },
    Sgate {
        r: f64,
        phi: f64,
    },
    Rgate {
        phi: f64,
    },
    Kgate {
        kappa: f64,
    },
    Vgate {
        gamma: f64,
    },
    BSgate {
        theta: f64,
        phi: f64,
    },
    S2gate {
        r: f64,
        phi: f64,
    },
    MZgate {
        phi_in: f64,
        phi_ex: f64,
    },
    CKgate {
        kappa: f64,
    },
    /// Any passive two-mode gate from its 2x2 mode matrix (no real parameters): the factors
    /// of an Interferometer.
    Passive2 {
        w: passive::W2,
    },
}

/// How a gate's matrix is stored (and so which `apply_*` runs it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Structure {
    /// `cutoff` diagonal entries.
    Diagonal,
    /// `cutoff x cutoff` row-major.
    Dense1,
    /// Sector data over a [`SectorTable`](super::gates::SectorTable) of this kind.
    Sectors(SectorKind),
    /// Two-mode diagonal, `cutoff^2` entries `d[n0 * c + n1]`.
    Diag2,
}

impl Gate {
    /// Build from an op name (SF spelling or alias) and its numeric parameters in the gate
    /// table's order; the table's defaults ([`crate::sema::gates`]) fill omitted trailing
    /// parameters.
    pub fn from_name(name: &str, p: &[f64]) -> Result<Gate, SimError> {
        let spec = gates_table::lookup(name)
            .filter(|s| s.kind == OpKind::Gate)
            .ok_or_else(|| SimError::Unsupported(name.to_string()))?;
        let get = numeric_params(spec, p)?;
        Ok(match spec.name {
            "Dgate" => Gate::Dgate {
                r: get(0)?,
                phi: get(1)?,
            },
            "Sgate" => Gate::Sgate {
                r: get(0)?,
                phi: get(1)?,
            },
            "Rgate" => Gate::Rgate { phi: get(0)? },
            "Kgate" => Gate::Kgate { kappa: get(0)? },
            "Vgate" => Gate::Vgate { gamma: get(0)? },
            "BSgate" => Gate::BSgate {
                theta: get(0)?,
                phi: get(1)?,
            },
            "S2gate" => Gate::S2gate {
                r: get(0)?,
                phi: get(1)?,
            },
            "MZgate" => Gate::MZgate {
                phi_in: get(0)?,
                phi_ex: get(1)?,
            },
            "CKgate" => Gate::CKgate { kappa: get(0)? },
            _ => return Err(SimError::Unsupported(name.to_string())),
        })
    }

    /// Number of modes the gate acts on.
    pub fn num_modes(&self) -> usize {
        match self {
            Gate::BSgate { .. }
            | Gate::S2gate { .. }
            | Gate::MZgate { .. }
            | Gate::CKgate { .. }
            | Gate::Passive2 { .. } => 2,
            _ => 1,
        }
    }

    /// The real parameters in SF order.
    pub fn params(&self) -> Vec<f64> {
        match *self {
            Gate::Dgate { r, phi } | Gate::Sgate { r, phi } | Gate::S2gate { r, phi } => {
                vec![r, phi]
            }
            Gate::Rgate { phi } => vec![phi],
            Gate::Kgate { kappa } => vec![kappa],
            Gate::Vgate { gamma } => vec![gamma],
            Gate::BSgate { theta, phi } => vec![theta, phi],
            Gate::MZgate { phi_in, phi_ex } => vec![phi_in, phi_ex],
            Gate::CKgate { kappa } => vec![kappa],
            Gate::Passive2 { .. } => vec![],
        }
    }

    pub fn structure(&self) -> Structure {
        match self {
            Gate::Rgate { .. } | Gate::Kgate { .. } => Structure::Diagonal,
            Gate::BSgate { .. } | Gate::MZgate { .. } | Gate::Passive2 { .. } => {
                Structure::Sectors(SectorKind::Sum)
            }
            Gate::CKgate { .. } => Structure::Diag2,
            Gate::S2gate { .. } => Structure::Sectors(SectorKind::Diff),
            _ => Structure::Dense1,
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
                super::gates::displaced_squeezed::ket(r_d, phi_d, r_s, phi_s, out);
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
