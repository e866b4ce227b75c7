//! Where Strawberry Fields 0.23 computes something else than cvc for an `.xbb` program (lints
//! on the lowered program, so folded constants are seen): the facts here are shared with the
//! Blackbird writer (`ir/export.rs`), which avoids each of them.
//!
//! Each fact was checked against Strawberry Fields 0.23.0's fock backend (see
//! docs/strawberryfields.md for the minimal programs).

use crate::diag::Diagnostic;
use crate::ir::program::{Arg, Expr, Op, Program, Value};
use crate::sema::gates::{self, OpKind};

/// Gates whose first parameter at exactly zero is not the identity. SF's `Gate.apply` skips
/// every gate whose first parameter is zero (`if np.all(z == 0): return`), which is right for
/// `Dgate(0, phi)`, `Sgate(0, phi)`, `BSgate(0, phi)`, ... but drops `MZgate(0, phi_ex)`,
/// whose phase `phi_ex` and two 50:50 beamsplitters still act.
pub const ZERO_FIRST_NOT_IDENTITY: &[&str] = &["MZgate", "sMZgate"];

/// SF's regulariser in the DisplacedSqueezed amplitudes: `H_n(gamma / sqrt(e^{i phi} sinh 2r
/// + 1e-10))` (fockbackend/ops.py); below `|sinh 2r| = 1e-2` it moves the Hermite argument by
/// more than 1e-8 relative. At `|r| <= 1e-8` SF takes the coherent state instead (allclose).
pub const DS_REGULARISER: f64 = 1e-10;
const DS_WARN_SINH: f64 = 1e-2;
const SF_ALLCLOSE_ATOL: f64 = 1e-8;

/// A compile-time real value of an argument (an int, a float or a real complex).
pub fn const_real(a: &Arg) -> Option<f64> {
    match a {
        Arg::Value(Value::Int(i)) => Some(*i as f64),
        Arg::Value(Value::Float(f)) => Some(*f),
        Arg::Value(Value::Complex(z)) if z.im == 0.0 => Some(z.re),
        Arg::Expr(Expr::Const(c)) => Some(*c),
        _ => None,
    }
}

/// The argument given for parameter `i` of `op` (positional, or by its table name).
pub fn arg_of(op: &Op, i: usize) -> Option<&Arg> {
    if let Some(a) = op.args.get(i) {
        return Some(a);
    }
    let spec = gates::lookup(&op.name)?;
    let name = spec.params.get(i)?.name;
    op.kwargs.iter().find(|(k, _)| k == name).map(|(_, a)| a)
}

/// True when SF's fock backend leaves a pure state pure through `op`: a preparation of some
/// but not all modes traces them out (`prepare_multimode`: "a mixed product state"), and a
/// channel makes the state mixed.
pub fn keeps_sf_pure(op: &Op, modes: usize) -> bool {
    match gates::lookup(&op.name).map(|g| g.kind) {
        Some(OpKind::Channel) => false,
        Some(OpKind::Preparation) => op.modes.len() >= modes,
        _ => true,
    }
}

/// True when SF 0.23's pure-state two-mode path applies `op` to the wrong axes. Its
/// `apply_twomode_gate` swaps axes `0 <-> modes[0]`, then `1 <-> modes[1]`; when `modes[1]`
/// is 0 the second swap moves the wrong axis (mode 0 already sits at axis `modes[0]`). For
/// `[1, 0]` the gate lands on `[0, 1]` (wrong unless the gate is symmetric: S2gate is), for
/// `[k, 0]` with `k >= 2` on `[k, 1]`-like wrong pairs. The beamsplitter-based gates and
/// decompositions (CX, CZ, interferometers) reach the same path through their beamsplitters.
pub fn hits_sf_pure_axis_bug(op: &Op) -> bool {
    let Some(spec) = gates::lookup(&op.name) else {
        return false;
    };
    let m = &op.modes;
    match op.name.as_str() {
        "S2gate" => m.len() == 2 && m[1] == 0 && m[0] >= 2,
        "BSgate" | "MZgate" | "sMZgate" | "CXgate" | "CZgate" => m.len() == 2 && m[1] == 0,
        _ if spec.kind == OpKind::Decomposition => m.iter().skip(1).any(|&k| k == 0),
        _ => false,
    }
}

/// True when SF's DisplacedSqueezed formula is off by its regulariser for these constants.
pub fn ds_regulariser_matters(r_d: f64, r_s: f64) -> bool {
    r_d.abs() > SF_ALLCLOSE_ATOL
        && r_s.abs() > SF_ALLCLOSE_ATOL
        && (2.0 * r_s).sinh().abs() < DS_WARN_SINH
}

/// The lints of an `.xbb` program that SF 0.23 would compute differently (W0015-W0018).
pub fn sf_lints(prog: &Program) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let mut pure = true;
    for op in &prog.ops {
        if ZERO_FIRST_NOT_IDENTITY.contains(&op.name.as_str())
            && arg_of(op, 0).and_then(const_real) == Some(0.0)
        {
            out.push(
                Diagnostic::warning("W0015", format!("Strawberry Fields skips this `{}`", op.name))
                    .with_primary(op.span, "first parameter is exactly 0, but the gate is not the identity")
                    .with_note("SF 0.23's `Gate.apply` drops every gate whose first parameter is 0; cvc applies it")
                    .with_help("write the first parameter as `2*pi` (the same gate: it enters as e^{i phi_in}), or let `cvc export` do it"),
            );
        }
        if pure && hits_sf_pure_axis_bug(op) {
            out.push(
                Diagnostic::warning("W0016", format!("Strawberry Fields applies this `{}` to the wrong modes", op.name))
                    .with_primary(op.span, format!("modes {:?} of a pure state", op.modes))
                    .with_note("SF 0.23's pure-state two-mode path moves the wrong axis when the second mode is 0; its mixed-state path and cvc are right")
                    .with_help("list mode 0 first (BSgate(theta, phi) | [b, a] is BSgate(theta, pi - phi) | [a, b]), or let `cvc export` rewrite it"),
            );
        }
        if op.name == "DisplacedSqueezed" {
            if let (Some(r_d), Some(r_s)) = (
                arg_of(op, 0).and_then(const_real),
                arg_of(op, 2).and_then(const_real),
            ) {
                if ds_regulariser_matters(r_d, r_s) {
                    out.push(
                        Diagnostic::warning("W0017", "Strawberry Fields' DisplacedSqueezed is inexact at this small squeezing")
                            .with_primary(op.span, format!("squeezing r = {r_s:e}"))
                            .with_note(format!("SF 0.23 adds {DS_REGULARISER:e} under the square root of sinh(2r) in its amplitudes, an error of about {:.1e} relative here", DS_REGULARISER / (2.0 * r_s).sinh().abs()))
                            .with_help("write the squeezing as 0 (a coherent state) if it is meant to vanish, or use r >= 5e-3"),
                    );
                }
            }
        }
        if op.name == "Ket" {
            if let (Some(Arg::Value(Value::Array(a))), Some(c)) = (arg_of(op, 0), prog.cutoff) {
                let want = (c as f64).powi(op.modes.len().min(64) as i32);
                if (a.data.len() as f64) < want {
                    out.push(
                        Diagnostic::warning(
                            "W0018",
                            format!(
                                "this `Ket` has {} amplitudes, fewer than the cutoff's {want}",
                                a.data.len()
                            ),
                        )
                        .with_primary(op.span, "shorter than the cutoff")
                        .with_note(
                            "cvc pads it with zeros; SF 0.23 raises a ValueError preparing it",
                        )
                        .with_help("write every amplitude up to the cutoff (zeros included)"),
                    );
                }
            }
        }
        pure &= keeps_sf_pure(op, prog.modes);
    }
    out
}
