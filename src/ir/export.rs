//! The Blackbird writer (`cvc export --to xbb`): a lowered program as Blackbird 0.5 text that
//! Strawberry Fields 0.23 loads and runs to cvc's numbers. Loops are already unrolled and lets
//! folded by lowering; here params are bound (a checkpoint or their `~ init`), inputs bound or
//! left as free `{name}` parameters for SF's `bind`, and every SF defect of `portability.rs`
//! is written around. Outputs, which Blackbird cannot hold, become comments.

use crate::ir::expr::{fold_dag, func_name, SharedMemo};
use crate::ir::portability::{self, arg_of, ds_regulariser_matters, keeps_sf_pure};
use crate::ir::print::{expr_to_string, format_f64};
use crate::ir::program::{Arg, Array, BinaryOp, Expr, Func, Op, Program, ScalarType, Value};
use crate::sema::gates;
use crate::source::Span;
use std::f64::consts::{PI, TAU};
use std::fmt::Write;

/// What a program cannot be written as (a user's flags or file: a clear message, no panic).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    #[error("{0}")]
    Usage(String),
    /// `span`: the operation's statement (the CLI turns it into file:line:column).
    #[error("`{op}` cannot be written as Blackbird that Strawberry Fields 0.23 runs: {why}")]
    Unsupported { op: String, span: Span, why: String },
}

/// The values the written program is bound to.
#[derive(Clone, Debug, Default)]
pub struct ExportOptions {
    /// The flat parameter vector (`Program::param_count` values).
    pub params: Vec<f64>,
    /// Inputs bound to numbers, `(NAME, row-major values)`; the others stay free `{NAME}`
    /// (scalar) or `{NAME_i}` (element `i`, flat) parameters.
    pub inputs: Vec<(String, Vec<f64>)>,
    /// A line saying where the params came from, written as a comment.
    pub params_origin: String,
    /// The cutoff the written `target fock` line says, in place of the program's (the cutoff
    /// a checkpoint's params were trained at).
    pub cutoff: Option<usize>,
    /// Warnings written as `# WARNING: ...` comments at the top (e.g. what the params assume
    /// that SF does not do).
    pub warnings: Vec<String>,
}

/// A gate argument after binding: a number, or Blackbird text over free parameters.
#[derive(Clone, Debug, PartialEq)]
enum Sym {
    Num(f64),
    Text(String),
}

impl Sym {
    fn text(&self) -> String {
        match self {
            Sym::Num(x) => number(*x),
            Sym::Text(t) => t.clone(),
        }
    }

    /// The text as an operand (parenthesised unless atomic).
    fn operand(&self) -> String {
        match self {
            Sym::Num(x) if *x >= 0.0 && !x.is_sign_negative() => number(*x),
            Sym::Text(t) if t.starts_with('{') && t.ends_with('}') && !t.contains(' ') => t.clone(),
            other => format!("({})", other.text()),
        }
    }

    fn neg(&self) -> Sym {
        match self {
            Sym::Num(x) => Sym::Num(-x),
            t => Sym::Text(format!("-{}", t.operand())),
        }
    }

    fn add(&self, other: &Sym) -> Sym {
        match (self, other) {
            (Sym::Num(a), Sym::Num(b)) => Sym::Num(a + b),
            (a, b) => Sym::Text(format!("{} + {}", a.operand(), b.operand())),
        }
    }

    fn sub_from(&self, c: f64) -> Sym {
        match self {
            Sym::Num(x) => Sym::Num(c - x),
            t => Sym::Text(format!("{} - {}", number(c), t.operand())),
        }
    }
}

/// A float as Blackbird reads it back bit for bit: the shortest round-trip spelling.
fn number(x: f64) -> String {
    format_f64(x)
}

struct Binder<'a> {
    prog: &'a Program,
    opts: &'a ExportOptions,
    free: Vec<String>,
    /// The value of each shared `let` met so far.
    memo: SharedMemo<Sym>,
}

/// Longest text one inlined `let` may export as (Blackbird has no lets, so a chain of lets
/// each using the one before twice would double in length per line).
pub const MAX_EXPORT_LET_BYTES: usize = 1 << 20;

impl Binder<'_> {
    fn input_name(&self, input: usize, index: usize) -> String {
        let d = &self.prog.inputs[input];
        if d.shape.is_empty() {
            d.name.clone()
        } else {
            format!("{}_{index}", d.name)
        }
    }

    /// Binds params and given inputs and folds what is constant, with the arithmetic of cvc's
    /// tape (`Func::apply_real`, `pow_real`), so a folded number is the one cvc computes.
    fn eval(&mut self, e: &Expr, op: &Op) -> Result<Sym, ExportError> {
        let mut memo = std::mem::take(&mut self.memo);
        let r = fold_dag(e, &mut memo, &mut |x, kids: &[Sym]| self.sym(x, kids, op));
        self.memo = memo;
        r
    }

    /// The value of `e` from its children's values `kids`.
    fn sym(&mut self, e: &Expr, kids: &[Sym], op: &Op) -> Result<Sym, ExportError> {
        let unsupported = |why: String| ExportError::Unsupported {
            op: op.name.clone(),
            span: op.span,
            why,
        };
        Ok(match e {
            Expr::Const(c) => Sym::Num(*c),
            Expr::Param { param, index } => {
                let flat = self.prog.param_offset(*param) + index;
                Sym::Num(*self.opts.params.get(flat).ok_or_else(|| {
                    ExportError::Usage(format!(
                        "{} param values given, the program has {}",
                        self.opts.params.len(),
                        self.prog.param_count()
                    ))
                })?)
            }
            Expr::Input { input, index } => {
                let d = &self.prog.inputs[*input];
                match self.opts.inputs.iter().find(|(n, _)| *n == d.name) {
                    Some((_, v)) => Sym::Num(v[*index]),
                    None => {
                        let n = self.input_name(*input, *index);
                        if !self.free.contains(&n) {
                            self.free.push(n.clone());
                        }
                        Sym::Text(format!("{{{n}}}"))
                    }
                }
            }
            Expr::Free(n) => match self.opts.inputs.iter().find(|(k, _)| k == n) {
                Some((_, v)) if v.len() == 1 => Sym::Num(v[0]),
                _ => {
                    if !self.free.contains(n) {
                        self.free.push(n.clone());
                    }
                    Sym::Text(format!("{{{n}}}"))
                }
            },
            Expr::Measured(_) => {
                return Err(unsupported(
                    "feed-forward (measured values) is not exported".into(),
                ))
            }
            Expr::Observable(_) => {
                return Err(unsupported("an observable in a gate argument".into()))
            }
            Expr::Neg(_) => kids[0].neg(),
            Expr::Let(s) => match &kids[0] {
                Sym::Text(t) if t.len() > MAX_EXPORT_LET_BYTES => {
                    return Err(unsupported(format!(
                        "`{}` is longer than {MAX_EXPORT_LET_BYTES} bytes written out (Blackbird has no `let`; bind the inputs with --input to fold it)",
                        s.name
                    )))
                }
                k => k.clone(),
            },
            Expr::Binary(b, ..) => {
                let (x, y) = (&kids[0], &kids[1]);
                match (x, y) {
                    (Sym::Num(a), Sym::Num(c)) => Sym::Num(match b {
                        BinaryOp::Add => a + c,
                        BinaryOp::Sub => a - c,
                        BinaryOp::Mul => a * c,
                        BinaryOp::Div => a / c,
                        BinaryOp::Pow => Func::Pow.apply_real(&[*a, *c]),
                    }),
                    _ => {
                        let sym = match b {
                            BinaryOp::Add => "+",
                            BinaryOp::Sub => "-",
                            BinaryOp::Mul => "*",
                            BinaryOp::Div => "/",
                            BinaryOp::Pow => "**",
                        };
                        Sym::Text(format!("{} {sym} {}", x.operand(), y.operand()))
                    }
                }
            }
            Expr::Call(f, _) => {
                let nums: Option<Vec<f64>> = kids
                    .iter()
                    .map(|v| match v {
                        Sym::Num(x) => Some(*x),
                        Sym::Text(_) => None,
                    })
                    .collect();
                match nums {
                    Some(n) => Sym::Num(f.apply_real(&n)),
                    // Blackbird 0.5 evaluates functions with NumPy at load time and fails on a
                    // free parameter (`np.sin` of a sympy Symbol).
                    None => {
                        return Err(ExportError::Usage(format!(
                            "`{}` of an unbound input: Blackbird cannot apply functions to free parameters; bind the input with --input NAME=VALUES",
                            func_name(*f)
                        )))
                    }
                }
            }
        })
    }

    fn arg(
        &mut self,
        a: &Arg,
        op: &Op,
        arrays: &mut Vec<(String, Array)>,
    ) -> Result<String, ExportError> {
        Ok(match a {
            Arg::Expr(e) => self.eval(e, op)?.text(),
            Arg::Value(v) => value_text(v, arrays),
        })
    }
}

fn value_text(v: &Value, arrays: &mut Vec<(String, Array)>) -> String {
    match v {
        Value::Int(i) => i.to_string(),
        Value::Float(f) => number(*f),
        Value::Complex(z) => complex_text(z.re, z.im),
        Value::Bool(b) => if *b { "True" } else { "False" }.to_string(),
        Value::Str(s) => format!("\"{s}\""),
        Value::Array(a) => {
            let name = format!("cvc_array_{}", arrays.len());
            arrays.push((name.clone(), a.clone()));
            name
        }
    }
}

fn complex_text(re: f64, im: f64) -> String {
    let sign = if im.is_sign_negative() { "-" } else { "+" };
    format!("{}{sign}{}j", number(re), number(im.abs()))
}

/// A Blackbird array declaration (`complex array NAME[r, c] =` and its rows).
fn array_decl(name: &str, a: &Array) -> String {
    let (rows, cols) = match a.shape.as_slice() {
        [n] => (1, *n),
        [r, c] => (*r, *c),
        _ => (1, a.data.len()),
    };
    let ty = match a.dtype {
        ScalarType::Complex => "complex",
        ScalarType::Int => "int",
        ScalarType::Bool => "bool",
        _ => "float",
    };
    let mut s = format!("{ty} array {name}[{rows}, {cols}] =\n");
    for r in 0..rows {
        let row: Vec<String> = (0..cols)
            .map(|c| {
                let z = a.data[r * cols + c];
                match a.dtype {
                    ScalarType::Complex => complex_text(z.re, z.im),
                    ScalarType::Int => (z.re as i64).to_string(),
                    _ => number(z.re),
                }
            })
            .collect();
        let _ = writeln!(s, "    {}", row.join(", "));
    }
    s
}

fn modes_text(m: &[usize]) -> String {
    match m {
        [one] => one.to_string(),
        _ => format!(
            "[{}]",
            m.iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The real parameter `i` of `op` (given or its table default), bound.
fn real_param(b: &mut Binder, op: &Op, i: usize) -> Result<Sym, ExportError> {
    match arg_of(op, i) {
        Some(Arg::Expr(e)) => b.eval(e, op),
        Some(a @ Arg::Value(_)) => {
            portability::const_real(a)
                .map(Sym::Num)
                .ok_or_else(|| ExportError::Unsupported {
                    op: op.name.clone(),
                    span: op.span,
                    why: "expected a real argument".into(),
                })
        }
        None => match gates::lookup(&op.name)
            .and_then(|g| g.params.get(i))
            .and_then(|p| p.default)
        {
            Some(gates::DefaultValue::Real(x)) => Ok(Sym::Num(x)),
            _ => Err(ExportError::Unsupported {
                op: op.name.clone(),
                span: op.span,
                why: format!("argument {i} is missing"),
            }),
        },
    }
}

/// SF skips a gate whose first parameter is 0 (`Gate.apply`): for the gates where that is not
/// the identity, 2 pi is the same gate, since the parameter enters only as e^{i phi_in}.
fn not_skipped(first: Sym, op_name: &str) -> Sym {
    match first {
        Sym::Num(x) if x == 0.0 && portability::ZERO_FIRST_NOT_IDENTITY.contains(&op_name) => {
            Sym::Num(TAU)
        }
        other => other,
    }
}

/// The lines for a two-mode gate on `[b, 0]` of a pure state, in the ascending form SF 0.23
/// applies correctly (None: no parameter map; the caller switches SF to its mixed path).
///
/// BSgate: BS(theta, phi) = exp(theta (e^{i phi} a b^+ - e^{-i phi} a^+ b)). Exchanging the
/// modes gives the generator theta (e^{i phi} a^+ b - e^{-i phi} a b^+), which is the original
/// form with e^{i phi'} = -e^{-i phi}, i.e. phi' = pi - phi: BS(theta, phi) | [b, a] =
/// BS(theta, pi - phi) | [a, b].
///
/// MZgate (SF's decomposition): MZ(phi_in, phi_ex) | [a, b] = BS_h R_a(phi_in) BS_h R_a(phi_ex)
/// with BS_h = BS(pi/4, pi/2), which is symmetric (pi - pi/2 = pi/2). On [b, a] the phases sit
/// on b; R_b(t) = R_a(-t) e^{i t (n_a + n_b)}, and the total-number phase commutes with every
/// passive gate, so MZ(phi_in, phi_ex) | [b, a] = MZ(-phi_in, -phi_ex) | [a, b] followed by
/// R(phi_in + phi_ex) on both modes. All R gates are diagonal: exact at any cutoff.
///
/// S2gate: S2(r, phi) = exp(r (e^{-i phi} a b - e^{i phi} a^+ b^+)) is symmetric in a, b.
fn ascending_form(b: &mut Binder, op: &Op) -> Result<Option<Vec<String>>, ExportError> {
    let (hi, lo) = (op.modes[0], op.modes[1]);
    let pair = format!("[{lo}, {hi}]");
    Ok(match op.name.as_str() {
        "BSgate" => {
            let theta = real_param(b, op, 0)?;
            let phi = real_param(b, op, 1)?;
            Some(vec![format!(
                "BSgate({}, {}) | {pair}",
                theta.text(),
                phi.sub_from(PI).text()
            )])
        }
        "MZgate" => {
            let (pin, pex) = (real_param(b, op, 0)?, real_param(b, op, 1)?);
            let total = pin.add(&pex);
            let mut v = vec![format!(
                "MZgate({}, {}) | {pair}",
                not_skipped(pin.neg(), "MZgate").text(),
                pex.neg().text()
            )];
            v.push(format!("Rgate({}) | {lo}", total.text()));
            v.push(format!("Rgate({}) | {hi}", total.text()));
            Some(v)
        }
        "S2gate" => {
            let (r, phi) = (real_param(b, op, 0)?, real_param(b, op, 1)?);
            Some(vec![format!(
                "S2gate({}, {}) | {pair}",
                r.text(),
                phi.text()
            )])
        }
        _ => None,
    })
}

/// The program as Blackbird 0.5 text (see the module docs).
pub fn to_blackbird(prog: &Program, opts: &ExportOptions) -> Result<String, ExportError> {
    if opts.params.len() != prog.param_count() {
        return Err(ExportError::Usage(format!(
            "{} param values given, the program has {}",
            opts.params.len(),
            prog.param_count()
        )));
    }
    for (n, v) in &opts.inputs {
        let want = match prog.inputs.iter().find(|d| d.name == *n) {
            Some(d) => d.shape.iter().product::<usize>(),
            None if prog.free_params.contains(n) => 1,
            None => {
                return Err(ExportError::Usage(format!(
                    "the program has no input `{n}`"
                )))
            }
        };
        if v.len() != want {
            return Err(ExportError::Usage(format!(
                "input `{n}` needs {want} values, got {}",
                v.len()
            )));
        }
    }
    let mut b = Binder {
        prog,
        opts,
        free: Vec::new(),
        memo: SharedMemo::default(),
    };
    let mut arrays: Vec<(String, Array)> = Vec::new();
    let mut body = String::new();
    let mut pure = true;
    for op in &prog.ops {
        let spec = gates::lookup(&op.name);
        if matches!(op.name.as_str(), "Ket" | "DensityMatrix") {
            return Err(ExportError::Unsupported {
                op: op.name.clone(),
                span: op.span,
                why: "Blackbird arrays are 2-D and SF 0.23 fails to prepare a state from one"
                    .into(),
            });
        }
        if pure && portability::hits_sf_pure_axis_bug(op) {
            match ascending_form(&mut b, op)? {
                Some(lines) => {
                    let _ = writeln!(
                        body,
                        "# {} on {:?} in the ascending order SF 0.23's pure-state path applies correctly",
                        op.name, op.modes
                    );
                    for l in lines {
                        let _ = writeln!(body, "{l}");
                    }
                    pure &= keeps_sf_pure(op, prog.modes);
                    continue;
                }
                None => {
                    // LossChannel(1) is the identity (Kraus operators T^{n/2} = 1 and zero
                    // for the rest) and moves SF to its density-matrix path, which is right.
                    let _ = writeln!(body, "# the identity, so that SF 0.23 applies the next gate on its (correct) mixed-state path");
                    let _ = writeln!(body, "LossChannel(1.0) | {}", op.modes[0]);
                    pure = false;
                }
            }
        }
        let mut args: Vec<String> = Vec::new();
        for (i, a) in op.args.iter().enumerate() {
            let t = match (i, a) {
                (0, Arg::Expr(_)) | (0, Arg::Value(Value::Int(_) | Value::Float(_))) => {
                    let v = real_param(&mut b, op, 0)?;
                    not_skipped(v, &op.name).text()
                }
                _ => b.arg(a, op, &mut arrays)?,
            };
            args.push(t);
        }
        for (k, a) in &op.kwargs {
            let first = spec.and_then(|g| g.params.first()).map(|p| p.name) == Some(k.as_str());
            let t = if first && (portability::const_real(a).is_some() || matches!(a, Arg::Expr(_)))
            {
                not_skipped(real_param(&mut b, op, 0)?, &op.name).text()
            } else {
                b.arg(a, op, &mut arrays)?
            };
            args.push(format!("{k}={t}"));
        }
        if op.name == "DisplacedSqueezed" {
            if let (Ok(Sym::Num(rd)), Ok(Sym::Num(rs))) =
                (real_param(&mut b, op, 0), real_param(&mut b, op, 2))
            {
                if ds_regulariser_matters(rd, rs) {
                    let _ = writeln!(body, "# SF 0.23 adds 1e-10 under sqrt(sinh(2r)) in this state's amplitudes: expect a relative error near {:.1e}", 1e-10 / (2.0 * rs).sinh().abs());
                }
            }
        }
        let call = if op.has_parens || !args.is_empty() {
            format!("{}({})", op.name, args.join(", "))
        } else {
            op.name.clone()
        };
        let _ = writeln!(body, "{call} | {}", modes_text(&op.modes));
        pure &= keeps_sf_pure(op, prog.modes);
    }
    let mut out = String::new();
    let name = if prog.name.is_empty() {
        "cvc_export".to_string()
    } else {
        crate::sema::portability::blackbird_name_like(&prog.name)
    };
    let _ = writeln!(
        out,
        "# Written by `cvc export --to xbb` for Strawberry Fields 0.23 (Blackbird 0.5)."
    );
    if !opts.params_origin.is_empty() && prog.param_count() > 0 {
        let _ = writeln!(out, "# params: {}", opts.params_origin);
    }
    for w in &opts.warnings {
        let _ = writeln!(out, "# WARNING: {w}");
    }
    let cutoff = opts.cutoff.or(prog.cutoff);
    if let (Some(c), Some(p)) = (opts.cutoff, prog.cutoff) {
        if c != p {
            let _ = writeln!(
                out,
                "# cutoff_dim={c}, the cutoff the params were trained at (the source says {p})"
            );
        }
    }
    for (n, v) in &opts.inputs {
        let vals: Vec<String> = v.iter().map(|x| number(*x)).collect();
        let _ = writeln!(out, "# input {n} = [{}]", vals.join(", "));
    }
    if !b.free.is_empty() {
        let _ = writeln!(
            out,
            "# free parameters for `prog.bind` / `eng.run(args=...)`: {}",
            b.free.join(", ")
        );
    }
    for o in &prog.outputs {
        let el: Vec<String> = o.elements.iter().map(|e| expr_to_string(e, prog)).collect();
        let _ = writeln!(
            out,
            "# output {} = [{}]  (not expressible in Blackbird)",
            o.name,
            el.join(", ")
        );
    }
    let _ = writeln!(out, "name {name}");
    let _ = writeln!(out, "version 1.0");
    match (&prog.target, cutoff) {
        (Some(t), _) => {
            let mut o: Vec<String> = t
                .options
                .iter()
                .map(|(k, v)| match (k.as_str(), opts.cutoff) {
                    ("cutoff_dim", Some(c)) => format!("{k}={c}"),
                    _ => format!("{k}={}", value_text(v, &mut Vec::new())),
                })
                .collect();
            if let (Some(c), false) = (
                opts.cutoff,
                t.options.iter().any(|(k, _)| k == "cutoff_dim"),
            ) {
                o.push(format!("cutoff_dim={c}"));
            }
            if o.is_empty() {
                let _ = writeln!(out, "target {}", t.name);
            } else {
                let _ = writeln!(out, "target {} ({})", t.name, o.join(", "));
            }
        }
        (None, Some(c)) => {
            let _ = writeln!(out, "target fock (cutoff_dim={c})");
        }
        (None, None) => {}
    }
    if let Some(t) = &prog.program_type {
        let _ = writeln!(out, "type {}", t.name);
    }
    out.push('\n');
    for (n, a) in &arrays {
        out.push_str(&array_decl(n, a));
        out.push('\n');
    }
    out.push_str(&body);
    Ok(out)
}
