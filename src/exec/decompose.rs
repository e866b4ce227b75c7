//! Operations as primitive gates on the tape: the composite gates (Xgate, Zgate, Pgate,
//! CXgate, CZgate, Fouriergate, Interferometer, GaussianTransform) and the
//! `Gaussian` preparation decomposed as Strawberry Fields 0.23 does, with their primitive
//! arguments as tape expressions of the composite's, so gradients flow through them.

use crate::exec::gates::{self, GateDef};
use crate::exec::ExecError;
use crate::ir::program::{Arg, Value};
use crate::ir::tape::{Node, NodeId, Tape};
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

/// Arguments of `op` for the real parameters of `def`, in `def.params` order.
fn resolve_args(
    def: &GateDef,
    op_name: &str,
    args: &[Arg],
    kwargs: &[(String, Arg)],
) -> Result<Vec<Option<Arg>>, ExecError> {
    if args.len() > def.params.len() {
        return Err(ExecError::BadArgument {
            op: op_name.to_string(),
            why: format!(
                "takes at most {} argument(s), got {}",
                def.params.len(),
                args.len()
            ),
        });
    }
    let mut out: Vec<Option<Arg>> = args.iter().cloned().map(Some).collect();
    out.resize(def.params.len(), None);
    for (k, v) in kwargs {
        match def.params.iter().position(|p| p == k) {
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
    use crate::sim::Gate;
    let factors = factors.map_err(|e| ExecError::BadArgument {
        op: name.to_string(),
        why: e.to_string(),
    })?;
    let mut v = Vec::with_capacity(factors.len());
    for fac in factors {
        let (gate, ids) = match fac.gate {
            Gate::Rgate { phi } => ("Rgate", vec![tape.constant(phi)]),
            Gate::Dgate { r, phi } => ("Dgate", vec![tape.constant(r), tape.constant(phi)]),
            Gate::Sgate { r, phi } => ("Sgate", vec![tape.constant(r), tape.constant(phi)]),
            Gate::BSgate { theta, phi } => {
                ("BSgate", vec![tape.constant(theta), tape.constant(phi)])
            }
            Gate::Passive2 { w } => {
                let mut ids = Vec::with_capacity(8);
                for z in [w[0][0], w[0][1], w[1][0], w[1][1]] {
                    ids.push(tape.constant(z.re));
                    ids.push(tape.constant(z.im));
                }
                ("Passive2", ids)
            }
            other => {
                return Err(ExecError::Unsupported {
                    op: name.to_string(),
                    why: format!("decomposition factor {other:?}"),
                })
            }
        };
        let on = fac.modes[..fac.gate.num_modes()]
            .iter()
            .map(|&k| modes[k])
            .collect();
        v.push((def(gate)?, ids, on));
    }
    Ok(v)
}

/// One op as primitive gates with argument nodes. Composite gates are decomposed exactly as
/// SF 0.23's Fock backend does (see `sim::gates::composite`), with the primitive arguments as
/// tape expressions of the composite's argument, so gradients flow through the decomposition.
pub(crate) fn expand(tape: &mut Tape, op: &crate::ir::program::Op) -> Result<Vec<Part>, ExecError> {
    use crate::ir::program::Func as F;
    use crate::ir::tape::Binary as B;
    use std::f64::consts::{FRAC_PI_2, PI};
    let name = op.name.as_str();
    let modes = op.modes.clone();
    let single = |tape: &mut Tape, default: f64| {
        let a = op.args.first().or_else(|| op.kwargs.first().map(|k| &k.1));
        arg_node(tape, name, a, Some(default), "p")
    };
    let need_modes = |n: usize| -> Result<(), ExecError> {
        if modes.len() != n {
            return Err(ExecError::BadArgument {
                op: name.to_string(),
                why: format!("acts on {n} mode(s), got {}", modes.len()),
            });
        }
        Ok(())
    };
    let k = |tape: &mut Tape, v: f64| tape.constant(v);
    let mul = |tape: &mut Tape, a: NodeId, b: NodeId| tape.push(Node::Binary(B::Mul, a, b));
    let un = |tape: &mut Tape, f: F, a: NodeId| tape.push(Node::Func1(f, a));
    let neg = |tape: &mut Tape, a: NodeId| tape.push(Node::Neg(a));
    match name {
        "Xgate" | "Zgate" => {
            need_modes(1)?;
            // Dgate(x / sqrt(2 hbar), 0) resp. Dgate(p / sqrt(2 hbar), pi/2), hbar = 2.
            let s = single(tape, 0.0)?;
            let half = k(tape, 0.5);
            let r = mul(tape, s, half);
            let phi = k(tape, if name == "Xgate" { 0.0 } else { FRAC_PI_2 });
            Ok(vec![(def("Dgate")?, vec![r, phi], modes)])
        }
        "Fouriergate" | "Fourier" => {
            need_modes(1)?;
            let t = k(tape, FRAC_PI_2);
            Ok(vec![(def("Rgate")?, vec![t], modes)])
        }
        "Pgate" => {
            need_modes(1)?;
            // t = s/2, r = acosh(sqrt(1 + t^2)) = |asinh t|, theta = atan t,
            // phi = -sign(t) pi/2 - theta: Sgate(r, phi) then Rgate(theta).
            let s = single(tape, 0.0)?;
            let half = k(tape, 0.5);
            let t = mul(tape, s, half);
            let ash = un(tape, F::Arcsinh, t);
            let r = un(tape, F::Abs, ash);
            let theta = un(tape, F::Arctan, t);
            let sg = un(tape, F::Sign, t);
            let mhp = k(tape, -FRAC_PI_2);
            let a = mul(tape, sg, mhp);
            let phi = tape.push(Node::Binary(B::Sub, a, theta));
            Ok(vec![
                (def("Sgate")?, vec![r, phi], modes.clone()),
                (def("Rgate")?, vec![theta], modes),
            ])
        }
        "CXgate" | "CZgate" => {
            need_modes(2)?;
            // r = asinh(-s/2), theta = atan2(-sech r, -tanh r) / 2:
            // BS(theta, 0), S(r, 0) | a, S(-r, 0) | b, BS(theta + pi/2, 0);
            // CZ = R(-pi/2) | b, CX, R(pi/2) | b.
            let s = single(tape, 1.0)?;
            let mh = k(tape, -0.5);
            let x = mul(tape, s, mh);
            let r = un(tape, F::Arcsinh, x);
            let ch = un(tape, F::Cosh, r);
            let one = k(tape, -1.0);
            let msech = tape.push(Node::Binary(B::Div, one, ch));
            let th = un(tape, F::Tanh, r);
            let mth = neg(tape, th);
            let at = tape.push(Node::Func2(F::Atan2, msech, mth));
            let theta = mul(tape, at, mh);
            let theta = neg(tape, theta); // 0.5 * atan2(..)
            let hp = k(tape, PI / 2.0);
            let theta2 = tape.push(Node::Binary(B::Add, theta, hp));
            let zero = k(tape, 0.0);
            let mr = neg(tape, r);
            let (a, b) = (modes[0], modes[1]);
            let mut v = Vec::new();
            if name == "CZgate" {
                let m = k(tape, -FRAC_PI_2);
                v.push((def("Rgate")?, vec![m], vec![b]));
            }
            v.push((def("BSgate")?, vec![theta, zero], vec![a, b]));
            v.push((def("Sgate")?, vec![r, zero], vec![a]));
            v.push((def("Sgate")?, vec![mr, zero], vec![b]));
            v.push((def("BSgate")?, vec![theta2, zero], vec![a, b]));
            if name == "CZgate" {
                let p = k(tape, FRAC_PI_2);
                v.push((def("Rgate")?, vec![p], vec![b]));
            }
            Ok(v)
        }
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

/// `op` as the one catalogue gate `d`, its arguments resolved by `d`'s parameter names.
pub(crate) fn primitive(
    tape: &mut Tape,
    op: &crate::ir::program::Op,
    d: &'static GateDef,
) -> Result<Part, ExecError> {
    let name = op.name.as_str();
    let args = resolve_args(d, name, &op.args, &op.kwargs)?;
    let mut ids = Vec::with_capacity(args.len());
    for (i, a) in args.iter().enumerate() {
        ids.push(arg_node(
            tape,
            name,
            a.as_ref(),
            d.defaults[i],
            d.params[i],
        )?);
    }
    Ok((d, ids, op.modes.clone()))
}
