//! The `operators` setting: Strawberry Fields' decompositions (the default) or the exact
//! operators, and the executor's exact gates (Pgate and Vgate from their exact matrix
//! elements, [`crate::sim::gates::exact`]).
//!
//! Under [`Operators::Exact`] every operation the executor runs is the truncation, once, of
//! the infinite-dimensional operator: the one- and two-mode primitives (Dgate, Sgate, Rgate,
//! Kgate, BSgate, MZgate, S2gate, CKgate, the preparations, LossChannel) already are, and so
//! are SF's decompositions that only interpose diagonal gates (Xgate, Zgate, Fouriergate,
//! a two-mode Interferometer: Rgates around one beamsplitter). Pgate and Vgate take their
//! exact elements here. CXgate, CZgate and an Interferometer on three or more modes, whose
//! SF readings truncate between non-diagonal factors on several modes, are one dense
//! `c^k x c^k` matrix ([`crate::exec::kernel::joint`]) of the exact operator
//! ([`crate::sim::gates::exact::gaussian_unitary`]), built once at compile time when their
//! arguments are constants. A CXgate or CZgate whose argument is an expression (a param, an
//! input) is instead a gate with its own `c^2 x c^2` matrix, rebuilt at each binding (or
//! evaluation) with its derivative `dU/ds = G U`
//! ([`crate::sim::gates::exact::two_mode_d_matrix`]), which the reverse pass contracts with
//! the joint kernel's weights ([`crate::exec::kernel::joint::joint_weights`]). The
//! Interferometer's argument is always a constant matrix. GaussianTransform and
//! Gaussian on two or more modes are refused under `Exact` rather than run inexactly.

use crate::exec::decompose::{array_arg, value_f64};
use crate::exec::gates::{Ctx, Form, GateDef};
use crate::exec::ExecError;
use crate::ir::program::{Arg, Op};
use crate::sim::gates::exact as ex;
use num_complex::Complex64 as C;

/// Which reading of the composite gates the executor compiles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Operators {
    /// Strawberry Fields 0.23's Fock-backend decompositions, truncated between factors, as
    /// SF computes them (every reference test's reading).
    #[default]
    Sf,
    /// The exact operators, truncated once (see the module docs for what is covered).
    Exact,
}

impl Operators {
    /// `"sf"` or `"exact"`.
    pub fn parse(s: &str) -> Option<Operators> {
        match s {
            "sf" => Some(Operators::Sf),
            "exact" => Some(Operators::Exact),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Operators::Sf => "sf",
            Operators::Exact => "exact",
        }
    }
}

/// Refuses, under [`Operators::Exact`], the ops whose exact operator the executor cannot run
/// (module docs).
pub(crate) fn check(op: &Op) -> Result<(), ExecError> {
    let m = op.modes.len();
    if matches!(op.name.as_str(), "GaussianTransform" | "Gaussian") && m >= 2 {
        return Err(ExecError::Unsupported {
            op: op.name.clone(),
            why: format!(
                "its exact operator on {m} modes is not run by the executor yet; under \
                 `operators = exact` it is refused rather than run as SF's truncated \
                 decomposition (use `--operators sf`)"
            ),
        });
    }
    Ok(())
}

/// The gate run, under [`Operators::Exact`], as one dense matrix on all its modes
/// ([`joint_matrix`]).
pub(crate) fn is_joint(op: &Op) -> bool {
    match op.name.as_str() {
        // A parametrised or input-dependent one is a gate with its own matrix and
        // derivative instead (`EXACT_GATES`).
        "CXgate" | "CZgate" => !matches!(
            op.args.first().or_else(|| op.kwargs.first().map(|a| &a.1)),
            Some(Arg::Expr(_))
        ),
        "Interferometer" => op.modes.len() >= 3,
        _ => false,
    }
}

/// Catalogue entry of a joint gate: its matrix lives with its kernel, built at compile time,
/// so there is nothing to build per evaluation and no argument node.
pub(crate) static JOINT_DEF: GateDef = GateDef::new("exact multi-mode gate", Form::Joint, b_joint);

fn b_joint(_: &[f64], _: &Ctx, _: &mut [C], _: Option<&mut [C]>) {}

/// The exact `c^k x c^k` matrix of a joint gate ([`is_joint`]) on its `k` modes (first mode
/// the most significant digit), its size checked against `max_bytes` first.
pub(crate) fn joint_matrix(op: &Op, c: usize, max_bytes: usize) -> Result<Vec<C>, ExecError> {
    let name = op.name.as_str();
    let bad = |why: String| ExecError::BadArgument {
        op: name.to_string(),
        why,
    };
    let k = op.modes.len();
    if name != "Interferometer" && k != 2 {
        return Err(bad(format!("acts on 2 mode(s), got {k}")));
    }
    for (i, m) in op.modes.iter().enumerate() {
        if op.modes[..i].contains(m) {
            return Err(bad(format!("mode {m} listed twice")));
        }
    }
    let d = (c as u128).pow(k as u32);
    let bytes = d * d * 16;
    if bytes > max_bytes as u128 {
        return Err(ExecError::TooLarge {
            what: "an exact multi-mode gate's matrix",
            bytes,
            limit: max_bytes as u128,
        });
    }
    let d = d as usize;
    let mut out = vec![C::new(0.0, 0.0); d * d];
    if name == "Interferometer" {
        let w = array_arg(op)?;
        if w.len() != k * k {
            return Err(bad(format!(
                "needs a {k}x{k} matrix, got {} entries",
                w.len()
            )));
        }
        // W W^H = 1 (SF checks unitarity too); the Heisenberg map is a -> W a, B = 0.
        for i in 0..k {
            for j in 0..k {
                let z: C = (0..k).map(|l| w[i * k + l] * w[j * k + l].conj()).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (z - want).norm() > 1e-8 {
                    return Err(bad("the matrix is not unitary".to_string()));
                }
            }
        }
        ex::gaussian_unitary(&w, &vec![C::new(0.0, 0.0); k * k], k, c, true, &mut out);
        return Ok(out);
    }
    let arg = op.args.first().or_else(|| op.kwargs.first().map(|a| &a.1));
    let s = match arg {
        None => 1.0,
        Some(Arg::Value(v)) => value_f64(name, v)?,
        // `is_joint` sends an expression argument to the gate with its own matrix.
        Some(Arg::Expr(_)) => return Err(bad("internal: not a constant argument".to_string())),
    };
    if !s.is_finite() {
        return Err(bad(format!("argument {s} is not finite")));
    }
    let (a, b) = if name == "CXgate" {
        ex::cx_map(s)
    } else {
        ex::cz_map(s)
    };
    ex::gaussian_unitary(&a, &b, 2, c, false, &mut out);
    Ok(out)
}

/// Whether `op` under [`Operators::Exact`] is another operator than Strawberry Fields runs
/// for it (its truncated decomposition): the joint gates and the exact Pgate and Vgate. A
/// circuit trained with exact operators computes something else in SF exactly when it has
/// one of these.
pub fn differs_from_sf(op: &Op) -> bool {
    match op.name.as_str() {
        "CXgate" | "CZgate" => true,
        "Interferometer" => op.modes.len() >= 3,
        name => exact_def(name).is_some(),
    }
}

/// The exact catalogue entry replacing `name`'s SF reading, if any.
pub(crate) fn exact_def(name: &str) -> Option<&'static GateDef> {
    EXACT_GATES.iter().find(|d| d.name == name)
}

thread_local! {
    /// Pgate's derivative scratch (`(c + 2)^2`), sized once per thread and cutoff.
    static PGATE_SCRATCH: std::cell::RefCell<Vec<C>> = const { std::cell::RefCell::new(Vec::new()) };
    /// Vgate's quadrature rule for the last cutoff built on this thread.
    static VGATE_RULE: std::cell::RefCell<Option<ex::VgateQuadrature>> =
        const { std::cell::RefCell::new(None) };
}

fn b_pgate_exact(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    match d {
        None => ex::pgate_matrix(a[0], x.c, u),
        Some(d) => PGATE_SCRATCH.with(|cell| {
            let mut big = cell.borrow_mut();
            let n = (x.c + 2) * (x.c + 2);
            if big.len() != n {
                big.clear();
                big.resize(n, C::new(0.0, 0.0));
            }
            ex::pgate_d_matrix(a[0], x.c, u, &mut d[..u.len()], &mut big)
        }),
    }
}

thread_local! {
    /// CXgate's and CZgate's matrix at cutoff `c + 1` for their derivatives (`(c + 1)^4`).
    static TWO_MODE_SCRATCH: std::cell::RefCell<Vec<C>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn b_two_mode(cz: bool, a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    TWO_MODE_SCRATCH.with(|cell| {
        let d = d.map(|d| &mut d[..u.len()]);
        ex::two_mode_d_matrix(cz, a[0], x.c, u, d, &mut cell.borrow_mut())
    })
}

fn b_cx_exact(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    b_two_mode(false, a, x, u, d)
}

fn b_cz_exact(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    b_two_mode(true, a, x, u, d)
}

fn b_vgate_exact(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    VGATE_RULE.with(|cell| {
        let mut rule = cell.borrow_mut();
        if rule.as_ref().map(|r| r.cutoff) != Some(x.c) {
            *rule = Some(ex::VgateQuadrature::new(x.c));
        }
        if let Some(r) = rule.as_ref() {
            r.matrix(a[0], u);
            if let Some(d) = d {
                r.d_matrix(a[0], &mut d[..u.len()]);
            }
        }
    });
}

/// The exact gates, under the names of the SF readings they replace.
static EXACT_GATES: &[GateDef] = &[
    GateDef {
        active: &[0],
        ..GateDef::new("Pgate", Form::Dense, b_pgate_exact)
    },
    GateDef::new("Vgate", Form::Dense, b_vgate_exact),
    // A parametrised CXgate or CZgate: its `c^2 x c^2` matrix and derivative built per
    // binding (per evaluation when input-dependent) into the gate's own storage.
    GateDef {
        active: &[0],
        ..GateDef::new("CXgate", Form::Joint, b_cx_exact)
    },
    GateDef {
        active: &[0],
        ..GateDef::new("CZgate", Form::Joint, b_cz_exact)
    },
];
