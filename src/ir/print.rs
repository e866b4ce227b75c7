//! The printed forms of the IR: expressions in `.cv` syntax, and a lowered program as JSON
//! or as a readable listing (`cvc lower`).

use super::expr::{fold_dag, func_name, SharedMemo};
use super::program::*;
use std::collections::HashMap;
use std::convert::Infallible;

/// Longest text (in bytes) a shared `let` is printed inline with: a longer one (a chain of
/// lets can double in length per line) is printed by its name, defined once in a listing.
pub const INLINE_LET_BYTES: usize = 2_000;

/// Binding strength of an expression's top node (Python's precedence).
fn prec(e: &Expr) -> u8 {
    match e {
        Expr::Binary(BinaryOp::Add | BinaryOp::Sub, ..) => 1,
        Expr::Binary(BinaryOp::Mul | BinaryOp::Div, ..) => 2,
        Expr::Neg(_) => 3,
        Expr::Binary(BinaryOp::Pow, ..) => 4,
        Expr::Const(c) if *c < 0.0 => 3,
        _ => 5,
    }
}

/// Writes expressions of one program in `.cv` syntax, each shared `let` once: inline when
/// its text is short, else by name, with the definition kept in [`Printer::named`].
pub struct Printer<'p> {
    prog: &'p Program,
    memo: SharedMemo<(String, u8)>,
    /// (name, text) of the lets printed by name, each after the lets it uses.
    pub named: Vec<(String, String)>,
    /// How many named lets took each name (a repeated name gets a `'k` suffix).
    taken: HashMap<String, usize>,
}

impl<'p> Printer<'p> {
    pub fn new(prog: &'p Program) -> Printer<'p> {
        Printer {
            prog,
            memo: SharedMemo::default(),
            named: Vec::new(),
            taken: HashMap::new(),
        }
    }

    /// The text of `e`.
    pub fn expr(&mut self, e: &Expr) -> String {
        let mut memo = std::mem::take(&mut self.memo);
        let r: Result<(String, u8), Infallible> =
            fold_dag(e, &mut memo, &mut |x, kids| Ok(self.node(x, kids)));
        self.memo = memo;
        match r {
            Ok((s, _)) => s,
            Err(never) => match never {},
        }
    }

    /// The text and precedence of `e` from its children's.
    fn node(&mut self, e: &Expr, kids: &[(String, u8)]) -> (String, u8) {
        fn wrap((s, p): &(String, u8), min: u8) -> String {
            if *p < min {
                format!("({s})")
            } else {
                s.clone()
            }
        }
        let prog = self.prog;
        let text = match e {
            Expr::Const(c) => format_f64(*c),
            Expr::Input { input, index } => match prog.inputs.get(*input) {
                Some(d) => format!("{}{}", d.name, idx(&d.shape, *index)),
                None => format!("input{input}[{index}]"),
            },
            Expr::Param { param, index } => match prog.params.get(*param) {
                Some(d) => format!("{}{}", d.name, idx(&d.shape, *index)),
                None => format!("param{param}[{index}]"),
            },
            Expr::Free(n) => format!("{{{n}}}"),
            Expr::Measured(m) => format!("q{m}"),
            Expr::Neg(_) => format!("-{}", wrap(&kids[0], 4)),
            Expr::Binary(op, ..) => {
                let (sym, p) = match op {
                    BinaryOp::Add => ("+", 1),
                    BinaryOp::Sub => ("-", 1),
                    BinaryOp::Mul => ("*", 2),
                    BinaryOp::Div => ("/", 2),
                    BinaryOp::Pow => ("**", 4),
                };
                let (lmin, rmin) = if *op == BinaryOp::Pow {
                    (5, 4)
                } else {
                    (p, p + 1)
                };
                let (a, b) = (wrap(&kids[0], lmin), wrap(&kids[1], rmin));
                if *op == BinaryOp::Pow || *op == BinaryOp::Mul || *op == BinaryOp::Div {
                    format!("{a}{sym}{b}")
                } else {
                    format!("{a} {sym} {b}")
                }
            }
            Expr::Call(f, _) => {
                let a: Vec<&str> = kids.iter().map(|(s, _)| s.as_str()).collect();
                format!("{}({})", func_name(*f), a.join(", "))
            }
            Expr::Observable(o) => {
                let stat = match o.stat {
                    Stat::Mean => "mean",
                    Stat::Var => "var",
                };
                match o.kind {
                    ObservableKind::X(m) => format!("{stat}(X({m}))"),
                    ObservableKind::P(m) => format!("{stat}(P({m}))"),
                    ObservableKind::N(m) => format!("{stat}(N({m}))"),
                    ObservableKind::Quad(m, phi) => {
                        format!("{stat}(Quad({m}, {}))", format_f64(phi))
                    }
                    ObservableKind::Norm => "norm()".to_string(),
                }
            }
            Expr::Let(s) => {
                let (text, p) = &kids[0];
                if text.len() <= INLINE_LET_BYTES {
                    return (text.clone(), *p);
                }
                let k = self.taken.entry(s.name.clone()).or_insert(0);
                *k += 1;
                let name = if *k == 1 {
                    s.name.clone()
                } else {
                    format!("{}'{}", s.name, *k - 1)
                };
                self.named.push((name.clone(), text.clone()));
                return (name, 5);
            }
        };
        (text, prec(e))
    }
}

/// `[i, j]` of a flat row-major index into `shape` (empty for a scalar).
fn idx(shape: &[usize], mut flat: usize) -> String {
    if shape.is_empty() {
        return String::new();
    }
    let mut parts = vec![0; shape.len()];
    for (k, n) in shape.iter().enumerate().rev() {
        let n = (*n).max(1);
        parts[k] = flat % n;
        flat /= n;
    }
    let s: Vec<String> = parts.iter().map(|p| p.to_string()).collect();
    format!("[{}]", s.join(", "))
}

/// Writes an expression in `.cv` syntax (Python precedence), naming inputs and params as the
/// program declares them; a `let` too long to inline is written by its name.
pub fn expr_to_string(e: &Expr, prog: &Program) -> String {
    Printer::new(prog).expr(e)
}

/// Shortest round-trip spelling of a float, always with a `.` or exponent.
pub fn format_f64(x: f64) -> String {
    let s = format!("{x:?}");
    s
}

fn value_json(v: &Value) -> serde_json::Value {
    use serde_json::json;
    match v {
        Value::Int(i) => json!(i),
        Value::Float(f) => float_json(*f),
        Value::Complex(c) => json!({"complex": [float_json(c.re), float_json(c.im)]}),
        Value::Bool(b) => json!(b),
        Value::Str(s) => json!(s),
        Value::Array(a) => {
            let data: Vec<serde_json::Value> = a
                .data
                .iter()
                .map(|c| match a.dtype {
                    ScalarType::Complex => json!({"complex": [float_json(c.re), float_json(c.im)]}),
                    ScalarType::Int => json!(c.re as i64),
                    ScalarType::Bool => json!(c.re != 0.0),
                    _ => float_json(c.re),
                })
                .collect();
            let dtype = match a.dtype {
                ScalarType::Int => "int",
                ScalarType::Float => "float",
                ScalarType::Complex => "complex",
                ScalarType::Bool => "bool",
                ScalarType::Str => "str",
            };
            json!({"array": {"dtype": dtype, "shape": a.shape, "data": data}})
        }
    }
}

/// Non-finite floats as strings (JSON has no NaN), as the Blackbird manifest writes them.
fn float_json(f: f64) -> serde_json::Value {
    if f.is_finite() {
        serde_json::json!(f)
    } else {
        serde_json::json!(format!("{f}"))
    }
}

fn arg_json(a: &Arg, pr: &mut Printer) -> serde_json::Value {
    match a {
        Arg::Value(v) => value_json(v),
        Arg::Expr(e) => serde_json::json!({"expr": pr.expr(e)}),
    }
}

fn init_json(i: &ParamInit) -> serde_json::Value {
    use serde_json::json;
    match i {
        ParamInit::Zeros => json!({"zeros": []}),
        ParamInit::Const(v) => json!({"const": [v]}),
        ParamInit::Normal { mean, std } => json!({"normal": [mean, std]}),
        ParamInit::Uniform { low, high } => json!({"uniform": [low, high]}),
    }
}

/// `{"name","modes","cutoff","inputs","params","outputs","ops":[{"op","args","kwargs","modes"}]}`,
/// and `"lets": [{"name","expr"}]` when a `let` is too long to print inline.
pub fn program_json(prog: &Program) -> serde_json::Value {
    use serde_json::json;
    let mut pr = Printer::new(prog);
    let ops: Vec<serde_json::Value> = prog
        .ops
        .iter()
        .map(|op| {
            let mut o = serde_json::Map::new();
            o.insert("op".into(), json!(op.name));
            if op.has_parens {
                o.insert(
                    "args".into(),
                    op.args.iter().map(|a| arg_json(a, &mut pr)).collect(),
                );
                let kw: serde_json::Map<String, serde_json::Value> = op
                    .kwargs
                    .iter()
                    .map(|(k, a)| (k.clone(), arg_json(a, &mut pr)))
                    .collect();
                o.insert("kwargs".into(), serde_json::Value::Object(kw));
            }
            o.insert("modes".into(), json!(op.modes));
            if let Some(ins) = &op.inserted {
                o.insert(
                    "inserted".into(),
                    json!({"cause": ins.cause.label(), "after": ins.after}),
                );
            }
            if !op.groups.is_empty() {
                o.insert(
                    "groups".into(),
                    op.groups
                        .iter()
                        .map(|g| json!({"id": g.id, "label": g.label}))
                        .collect(),
                );
            }
            serde_json::Value::Object(o)
        })
        .collect();
    let outputs: Vec<serde_json::Value> = prog.outputs.iter().map(|o| json!({"name": o.name, "shape": o.shape, "elements": o.elements.iter().map(|e| pr.expr(e)).collect::<Vec<_>>()})).collect();
    let mut out = json!({
        "name": prog.name,
        "version": prog.version,
        "target": prog.target.as_ref().map(|t| json!({"name": t.name, "options": t.options.iter().map(|(k, v)| (k.clone(), value_json(v))).collect::<serde_json::Map<_, _>>()})),
        "type": prog.program_type.as_ref().map(|t| json!({"name": t.name, "options": t.options.iter().map(|(k, v)| (k.clone(), value_json(v))).collect::<serde_json::Map<_, _>>()})),
        "modes": prog.modes,
        "cutoff": prog.cutoff,
        "inputs": prog.inputs.iter().map(|i| json!({"name": i.name, "shape": i.shape})).collect::<Vec<_>>(),
        "params": prog.params.iter().map(|p| json!({"name": p.name, "shape": p.shape, "init": init_json(&p.init)})).collect::<Vec<_>>(),
        "free_params": prog.free_params,
        "outputs": outputs,
        "ops": ops,
    });
    if !pr.named.is_empty() {
        out["lets"] = pr
            .named
            .iter()
            .map(|(n, e)| json!({"name": n, "expr": e}))
            .collect();
    }
    out
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Int(i) => i.to_string(),
        Value::Float(f) => format_f64(*f),
        Value::Complex(c) => format!(
            "{}{}{}j",
            format_f64(c.re),
            if c.im < 0.0 || (c.im == 0.0 && c.im.is_sign_negative()) {
                "-"
            } else {
                "+"
            },
            format_f64(c.im.abs())
        ),
        Value::Bool(b) => {
            if *b {
                "True".into()
            } else {
                "False".into()
            }
        }
        Value::Str(s) => format!("\"{s}\""),
        Value::Array(a) => format!(
            "<{} array {:?}>",
            match a.dtype {
                ScalarType::Int => "int",
                ScalarType::Float => "float",
                ScalarType::Complex => "complex",
                ScalarType::Bool => "bool",
                ScalarType::Str => "str",
            },
            a.shape
        ),
    }
}

/// A readable listing: header, declarations, the lets too long to print inline, then one op
/// per line (loop/def groups indented) and the outputs.
pub fn program_text(prog: &Program) -> String {
    use std::fmt::Write as _;
    let mut pr = Printer::new(prog);
    let mut s = String::new();
    let _ = writeln!(s, "name {}", prog.name);
    let _ = writeln!(
        s,
        "modes {}  cutoff {}",
        prog.modes,
        prog.cutoff
            .map(|c| c.to_string())
            .unwrap_or_else(|| "none".into())
    );
    let shape = |sh: &[usize]| {
        if sh.is_empty() {
            String::new()
        } else {
            let d: Vec<String> = sh.iter().map(|x| x.to_string()).collect();
            format!("[{}]", d.join(", "))
        }
    };
    for i in &prog.inputs {
        let _ = writeln!(s, "input {}{}", i.name, shape(&i.shape));
    }
    for p in &prog.params {
        let init = match &p.init {
            ParamInit::Zeros => "zeros".to_string(),
            ParamInit::Const(v) => format!("const({v:?})"),
            ParamInit::Normal { mean, std } => format!("normal({mean:?}, {std:?})"),
            ParamInit::Uniform { low, high } => format!("uniform({low:?}, {high:?})"),
        };
        let _ = writeln!(s, "param {}{} ~ {init}", p.name, shape(&p.shape));
    }
    if !prog.free_params.is_empty() {
        let _ = writeln!(s, "free {}", prog.free_params.join(", "));
    }
    let head = std::mem::take(&mut s);
    let mut last: Vec<usize> = Vec::new();
    for (k, op) in prog.ops.iter().enumerate() {
        let ids: Vec<usize> = op.groups.iter().map(|g| g.id).collect();
        for (d, g) in op.groups.iter().enumerate() {
            if last.get(d) != Some(&g.id) {
                let _ = writeln!(s, "{}# {}", "  ".repeat(d), g.label);
            }
        }
        last = ids;
        let mut args: Vec<String> = Vec::new();
        for a in &op.args {
            args.push(match a {
                Arg::Value(v) => value_text(v),
                Arg::Expr(e) => pr.expr(e),
            });
        }
        for (kk, a) in &op.kwargs {
            let v = match a {
                Arg::Value(v) => value_text(v),
                Arg::Expr(e) => pr.expr(e),
            };
            args.push(format!("{kk}={v}"));
        }
        let modes: Vec<String> = op.modes.iter().map(|m| m.to_string()).collect();
        let call = if op.has_parens {
            format!("{}({})", op.name, args.join(", "))
        } else {
            op.name.clone()
        };
        let mark = match &op.inserted {
            Some(ins) => match ins.after {
                Some(a) => format!("  # inserted: {} after op {a}", ins.cause.label()),
                None => format!("  # inserted: {}", ins.cause.label()),
            },
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "{}{k:4}  {call} | [{}]{mark}",
            "  ".repeat(op.groups.len()),
            modes.join(", ")
        );
    }
    for o in &prog.outputs {
        let el: Vec<String> = o.elements.iter().map(|e| pr.expr(e)).collect();
        if o.shape.is_empty() {
            let _ = writeln!(s, "output {} = {}", o.name, el.join(", "));
        } else {
            let _ = writeln!(s, "output {} = [{}]", o.name, el.join(", "));
        }
    }
    let mut lets = String::new();
    for (name, text) in &pr.named {
        let _ = writeln!(lets, "let {name} = {text}");
    }
    head + &lets + &s
}

/// A gate-table row as a call, `Sgate(r, phi=0.0)`: each parameter by name, with its default as
/// `.cv` source writes it. Shared by lowering's signature notes and the language server.
pub fn gate_call_text(spec: &crate::sema::gates::GateSpec) -> String {
    use crate::sema::gates::DefaultValue;
    let params: Vec<String> = spec
        .params
        .iter()
        .map(|p| match p.default {
            None => p.name.to_string(),
            Some(d) => {
                let text = match d {
                    DefaultValue::Real(x) => format_f64(x),
                    DefaultValue::Int(i) => i.to_string(),
                    DefaultValue::Bool(b) => if b { "True" } else { "False" }.to_string(),
                    DefaultValue::Str(s) => format!("\"{s}\""),
                    DefaultValue::None => "None".to_string(),
                };
                format!("{}={text}", p.name)
            }
        })
        .collect();
    format!("{}({})", spec.name, params.join(", "))
}
