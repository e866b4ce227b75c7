//! Operations as primitive gates on the tape: the composite gates (Xgate, Zgate, Pgate,
//! CXgate, CZgate, Fouriergate, Interferometer, GaussianTransform) and the
//! `Gaussian` preparation decomposed as Strawberry Fields 0.23 does, with their primitive
//! arguments as tape expressions of the composite's, so gradients flow through them.

use crate::exec::gates::{self, GateDef};
use crate::exec::ExecError;
use crate::ir::program::{Arg, Value};
use crate::ir::tape::{NodeId, Tape};
use crate::sema::gates::{DefaultValue, ParamSpec};
use crate::sim::gates::composite;
use crate::sim::gaussian::Step as GaussStep;
use num_complex::Complex64 as C;

pub(crate) fn value_f64(op: &str, v: &Value) -> Result<f64, ExecError> {
    match v {
        Value::Int(i) => Ok(*i as f64),
        Value::Float(f) => Ok(*f),
        Value::Complex(z) if z.im == 0.0 => Ok(z.re),
        other => Err(ExecError::BadArgument {
            op: op.to_string(),
            why: format!("expected a real number, got {other:?}"),
        }),
    }
}

/// Arguments of `op` for the real parameters `params` (a gate-table row's), in their order.
fn resolve_args(
    params: &[ParamSpec],
    op_name: &str,
    args: &[Arg],
    kwargs: &[(String, Arg)],
) -> Result<Vec<Option<Arg>>, ExecError> {
    if args.len() > params.len() {
        return Err(ExecError::BadArgument {
            op: op_name.to_string(),
            why: format!(
                "takes at most {} argument(s), got {}",
                params.len(),
                args.len()
            ),
        });
    }
    let mut out: Vec<Option<Arg>> = args.iter().cloned().map(Some).collect();
    out.resize(params.len(), None);
    for (k, v) in kwargs {
        match params.iter().position(|p| p.name == k) {
            Some(i) => out[i] = Some(v.clone()),
            None => {
                return Err(ExecError::BadArgument {
                    op: op_name.to_string(),
                    why: format!("unknown keyword argument `{k}`"),
                })
            }
        }
    }
    Ok(out)
}

/// A parameter's default as a number (`None`: required, or not a number).
fn real_default(p: &ParamSpec) -> Option<f64> {
    match p.default {
        Some(DefaultValue::Real(x)) => Some(x),
        Some(DefaultValue::Int(n)) => Some(n as f64),
        _ => None,
    }
}

pub(crate) fn array_arg(op: &crate::ir::program::Op) -> Result<Vec<C>, ExecError> {
    match op.args.first() {
        Some(Arg::Value(Value::Array(a))) => Ok(a.data.clone()),
        _ => Err(ExecError::BadArgument {
            op: op.name.clone(),
            why: "needs an array argument".to_string(),
        }),
    }
}

/// `Gaussian(V, r, decomp=True, tol=1e-6)` as SF 0.23's Fock backends run it
/// (`Gaussian._decompose`, hbar = 2, xxpp ordering), via [`crate::sim::gaussian::decompose`]:
/// the Williamson decomposition `V = S (D ⊕ D) S^T`, per mode Vacuum or
/// Thermal((d_i - 1) / 2), GaussianTransform(S) (Bloch-Messiah), then Xgate(r_x) and
/// Zgate(r_p) as Dgates; with SF's shortcuts (pure diagonal / per-mode block-diagonal V as
/// Squeezed states, mixed diagonal V with equal variances as Thermal states). V and r are
/// constants, so every factor is a constant gate.
pub(crate) fn gaussian_steps(op: &crate::ir::program::Op) -> Result<Vec<GaussStep>, ExecError> {
    let bad = |why: String| ExecError::BadArgument {
        op: op.name.clone(),
        why,
    };
    let m = op.modes.len();
    let d = 2 * m;
    let names = ["V", "r", "decomp", "tol"];
    if op.args.len() > names.len() {
        return Err(bad(format!(
            "takes at most 4 arguments (V, r, decomp, tol), got {}",
            op.args.len()
        )));
    }
    let mut a: Vec<Option<&Arg>> = op.args.iter().map(Some).collect();
    a.resize(names.len(), None);
    for (k, v) in &op.kwargs {
        match names.iter().position(|n| n == k) {
            Some(i) => a[i] = Some(v),
            None => return Err(bad(format!("unknown keyword argument `{k}`"))),
        }
    }
    let array = |i: usize| -> Result<Option<&crate::ir::program::Array>, ExecError> {
        match a[i] {
            None => Ok(None),
            Some(Arg::Value(Value::Array(x))) => Ok(Some(x)),
            Some(other) => Err(bad(format!(
                "`{}` must be a constant array, got {other:?}",
                names[i]
            ))),
        }
    };
    let v = array(0)?.ok_or_else(|| bad("needs a covariance matrix `V`".to_string()))?;
    if m == 0 || v.data.len() != d * d || (v.shape.len() == 2 && v.shape != [d, d]) {
        return Err(bad(format!(
            "needs a {d}x{d} covariance matrix for {m} mode(s), got shape {:?}",
            v.shape
        )));
    }
    let r = match array(1)? {
        None => Vec::new(),
        Some(x) => {
            if x.data.len() != d {
                return Err(bad(format!(
                    "vector of means `r` must have {d} entries, got {}",
                    x.data.len()
                )));
            }
            x.data
                .iter()
                .map(|z| {
                    if z.im == 0.0 && z.re.is_finite() {
                        Ok(z.re)
                    } else {
                        Err(bad(format!("means must be real and finite, got {z}")))
                    }
                })
                .collect::<Result<Vec<f64>, _>>()?
        }
    };
    match a[2] {
        None | Some(Arg::Value(Value::Bool(true))) => {}
        Some(Arg::Value(Value::Bool(false))) => {
            return Err(ExecError::Unsupported {
                op: op.name.clone(),
                why: "decomp=False (SF's Fock backends need the decomposition)".to_string(),
            })
        }
        Some(other) => return Err(bad(format!("`decomp` must be a boolean, got {other:?}"))),
    }
    let tol = match a[3] {
        None => 1e-6,
        Some(Arg::Value(x)) => value_f64(&op.name, x)?,
        Some(other) => return Err(bad(format!("`tol` must be a constant, got {other:?}"))),
    };
    crate::sim::gaussian::decompose(&v.data, &r, m, tol).map_err(|e| {
        let s = e.to_string();
        bad(s.strip_prefix("Gaussian: ").unwrap_or(&s).to_string())
    })
}

/// Tape node of one argument (a constant, an expression, or the default).
fn arg_node(
    tape: &mut Tape,
    op: &str,
    arg: Option<&Arg>,
    default: Option<f64>,
    pname: &str,
) -> Result<NodeId, ExecError> {
    match arg {
        Some(Arg::Value(v)) => Ok(tape.constant(value_f64(op, v)?)),
        Some(Arg::Expr(e)) => Ok(tape.add_expr(e)?),
        None => match default {
            Some(d) => Ok(tape.constant(d)),
            None => Err(ExecError::BadArgument {
                op: op.to_string(),
                why: format!("missing argument `{pname}`"),
            }),
        },
    }
}

pub(crate) type Part = (&'static GateDef, Vec<NodeId>, Vec<usize>);

pub(crate) fn def(name: &str) -> Result<&'static GateDef, ExecError> {
    gates::lookup(name).ok_or_else(|| ExecError::Unsupported {
        op: name.to_string(),
        why: "internal: missing catalogue entry".to_string(),
    })
}

/// A composite's constant factors (Interferometer, GaussianTransform) as primitive gates whose
/// arguments are tape constants; factor modes index into the op's `modes`.
pub(crate) fn factor_parts(
    tape: &mut Tape,
    name: &str,
    modes: &[usize],
    factors: Result<Vec<crate::sim::gates::interferometer::Factor>, crate::sim::SimError>,
) -> Result<Vec<Part>, ExecError> {
    let factors = factors.map_err(|e| ExecError::BadArgument {
        op: name.to_string(),
        why: e.to_string(),
    })?;
    let mut v = Vec::with_capacity(factors.len());
    for fac in factors {
        let ids = fac.gate.args().iter().map(|&x| tape.constant(x)).collect();
        let on = fac.modes[..fac.gate.num_modes()]
            .iter()
            .map(|&k| modes[k])
            .collect();
        v.push((fac.gate.def(), ids, on));
    }
    Ok(v)
}

/// One op as primitive gates with argument nodes. Composite gates are decomposed exactly as
/// SF 0.23's Fock backend does, by their one decomposition ([`crate::sim::gates::composite`])
/// built on the tape, so the primitive arguments are tape expressions of the composite's and
/// gradients flow through the decomposition.
pub(crate) fn expand(tape: &mut Tape, op: &crate::ir::program::Op) -> Result<Vec<Part>, ExecError> {
    let name = op.name.as_str();
    let modes = op.modes.clone();
    if let Some((comp, spec)) = composite::lookup(name) {
        let want = composite::num_modes(name).unwrap_or(1);
        if modes.len() != want {
            return Err(ExecError::BadArgument {
                op: name.to_string(),
                why: format!("acts on {want} mode(s), got {}", modes.len()),
            });
        }
        let mut args = Vec::with_capacity(spec.params.len());
        for (i, p) in spec.params.iter().enumerate() {
            let given = op
                .args
                .get(i)
                .or_else(|| op.kwargs.iter().find(|k| k.0 == p.name).map(|k| &k.1));
            args.push(arg_node(tape, name, given, real_default(p), p.name)?);
        }
        let mut parts = Vec::new();
        for f in (comp.expand)(tape, &args) {
            let on = f.modes.iter().map(|&k| modes[k]).collect();
            parts.push((def(f.gate)?, f.args, on));
        }
        return Ok(parts);
    }
    match name {
        "Interferometer" => {
            let u = array_arg(op)?;
            let f = crate::sim::gates::interferometer::decompose(&u, modes.len());
            factor_parts(tape, name, &modes, f)
        }
        "GaussianTransform" => {
            // SF 0.23: Bloch-Messiah S = O1 Z O2 as Interferometer(U2), Sgates, Interferometer(U1).
            let s = array_arg(op)?;
            let (mut vacuum, mut tol) = (false, 1e-10);
            let named = op.kwargs.iter().map(|(k, v)| (k.as_str(), v));
            for (key, val) in ["vacuum", "tol"]
                .into_iter()
                .zip(op.args.iter().skip(1))
                .chain(named)
            {
                match (key, val) {
                    ("vacuum", Arg::Value(Value::Bool(b))) => vacuum = *b,
                    ("tol", Arg::Value(Value::Float(t))) => tol = *t,
                    ("tol", Arg::Value(Value::Int(t))) => tol = *t as f64,
                    _ => {
                        return Err(ExecError::BadArgument {
                            op: name.to_string(),
                            why: format!("bad or unsupported argument `{key}`"),
                        })
                    }
                }
            }
            let f = crate::sim::gates::gaussian_transform::decompose(&s, modes.len(), vacuum, tol);
            factor_parts(tape, name, &modes, f)
        }
        _ => {
            let d = gates::lookup(name).ok_or_else(|| ExecError::Unsupported {
                op: name.to_string(),
                why: if name.starts_with("Measure") {
                    "measurements are not supported by the differentiable executor".to_string()
                } else {
                    "not in the executor's gate catalogue".to_string()
                },
            })?;
            Ok(vec![primitive(tape, op, d)?])
        }
    }
}

/// `op` as the one catalogue gate `d`, its arguments resolved by the parameter names and
/// defaults of the gate table's row.
pub(crate) fn primitive(
    tape: &mut Tape,
    op: &crate::ir::program::Op,
    d: &'static GateDef,
) -> Result<Part, ExecError> {
    let name = op.name.as_str();
    let spec = crate::sema::gates::lookup(d.name).ok_or_else(|| ExecError::Unsupported {
        op: name.to_string(),
        why: "internal: an executor-only gate has no row in the gate table".to_string(),
    })?;
    let args = resolve_args(spec.params, name, &op.args, &op.kwargs)?;
    let mut ids = Vec::with_capacity(args.len());
    for (a, p) in args.iter().zip(spec.params) {
        ids.push(arg_node(tape, name, a.as_ref(), real_default(p), p.name)?);
    }
    Ok((d, ids, op.modes.clone()))
}
