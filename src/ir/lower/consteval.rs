//! Compile-time evaluation of expressions: names, arithmetic (integer, real, complex and
//! symbolic, folded as far as constants go), arrays and indexing, and the expression
//! functions. [`ConstEvaluator`] borrows the walker; observables go to `observables.rs`.

use super::observables::ObservableReader;
use super::values::{as_complex, Arr, Bind, Val};
use super::Lowerer;
use crate::diag::Diagnostic;
use crate::ir::expr::{eval_expr, fold_binary, fold_call, fold_neg, func_name};
use crate::ir::program::*;
use crate::sema::{functions, gates, suggest};
use crate::source::Span;
use crate::syntax::ast::{self, BinOp as AstBin, ExprKind};
use crate::syntax::Dialect;
use num_complex::Complex64;

/// Evaluates expressions at compile time; borrows the walker for names and diagnostics.
pub(super) struct ConstEvaluator<'w, 'a> {
    pub(super) walker: &'w mut Lowerer<'a>,
}

impl Lowerer<'_> {
    /// Evaluates an expression at compile time; `None` after an error (already reported).
    pub(super) fn eval(&mut self, e: &ast::Expr) -> Option<Val> {
        ConstEvaluator { walker: self }.eval(e)
    }
}

/// `qN` names a measured value (mode N's last measurement result).
pub(super) fn is_measured_name(name: &str) -> Option<usize> {
    let digits = name.strip_prefix('q')?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The IR function a name calls (its arity is in the `sema::functions` table).
fn func_of(name: &str) -> Option<Func> {
    Some(match name {
        "sqrt" => Func::Sqrt,
        "exp" => Func::Exp,
        "log" => Func::Log,
        "sin" => Func::Sin,
        "cos" => Func::Cos,
        "tan" => Func::Tan,
        "arcsin" => Func::Arcsin,
        "arccos" => Func::Arccos,
        "arctan" | "atan" => Func::Arctan,
        "sinh" => Func::Sinh,
        "cosh" => Func::Cosh,
        "tanh" => Func::Tanh,
        "arcsinh" => Func::Arcsinh,
        "arccosh" => Func::Arccosh,
        "arctanh" => Func::Arctanh,
        "abs" => Func::Abs,
        "sign" => Func::Sign,
        "atan2" => Func::Atan2,
        "pow" => Func::Pow,
        "min" => Func::Min,
        "max" => Func::Max,
        "clip" => Func::Clip,
        _ => return None,
    })
}

/// The complex value of a one-argument function (for arguments outside the real domain).
fn apply_complex(f: Func, z: Complex64) -> Option<Complex64> {
    Some(match f {
        Func::Sqrt => z.sqrt(),
        Func::Exp => z.exp(),
        Func::Log => z.ln(),
        Func::Sin => z.sin(),
        Func::Cos => z.cos(),
        Func::Tan => z.tan(),
        Func::Arcsin => z.asin(),
        Func::Arccos => z.acos(),
        Func::Arctan => z.atan(),
        Func::Sinh => z.sinh(),
        Func::Cosh => z.cosh(),
        Func::Tanh => z.tanh(),
        Func::Arcsinh => z.asinh(),
        Func::Arccosh => z.acosh(),
        Func::Arctanh => z.atanh(),
        Func::Abs => Complex64::new(z.norm(), 0.0),
        _ => return None,
    })
}

impl ConstEvaluator<'_, '_> {
    /// Evaluates an expression at compile time; `None` after an error (already reported).
    pub(super) fn eval(&mut self, e: &ast::Expr) -> Option<Val> {
        match &e.kind {
            ExprKind::Int(i) => Some(Val::Int(*i)),
            ExprKind::Float(f) => Some(Val::Float(*f)),
            ExprKind::Complex { re, im, .. } => Some(Val::Complex(Complex64::new(*re, *im))),
            ExprKind::Str(s) => Some(Val::Str(s.clone())),
            ExprKind::Bool(b) => Some(Val::Bool(*b)),
            ExprKind::Free(n) => Some(Val::Sym(Expr::Free(n.clone()))),
            ExprKind::Error => None,
            ExprKind::Name(n) => self.read_name(n, e.span),
            ExprKind::Neg(a) => {
                let v = self.eval(a)?;
                self.unary_neg(v, e.span)
            }
            ExprKind::Pos(a) => {
                let v = self.eval(a)?;
                self.numeric(&v, e.span)?;
                Some(v)
            }
            ExprKind::Binary(op, a, b) => {
                let x = self.eval(a)?;
                let y = self.eval(b)?;
                let op = match op {
                    AstBin::Add => BinaryOp::Add,
                    AstBin::Sub => BinaryOp::Sub,
                    AstBin::Mul => BinaryOp::Mul,
                    AstBin::Div => BinaryOp::Div,
                    AstBin::Pow => BinaryOp::Pow,
                };
                self.binary(op, x, y, e.span)
            }
            ExprKind::List(items) => {
                let mut data = Vec::new();
                for it in items {
                    data.push(self.eval(it)?);
                }
                if data.iter().any(|d| matches!(d, Val::Arr(_))) {
                    // a list of equal-length rows is a 2-D array
                    let mut rows = Vec::new();
                    let mut cols = None;
                    for d in data {
                        match d {
                            Val::Arr(a)
                                if a.shape.len() == 1 && cols.is_none_or(|c| c == a.shape[0]) =>
                            {
                                cols = Some(a.shape[0]);
                                rows.extend(a.data);
                            }
                            _ => {
                                self.walker.err(
                                    "E0206",
                                    e.span,
                                    "nested lists must be rows of equal length",
                                    "ragged list",
                                );
                                return None;
                            }
                        }
                    }
                    let c = cols.unwrap_or(0);
                    let r = rows.len().checked_div(c).unwrap_or(0);
                    return Some(Val::Arr(Arr {
                        dtype: None,
                        shape: vec![r, c],
                        data: rows,
                    }));
                }
                Some(Val::Arr(Arr {
                    dtype: None,
                    shape: vec![data.len()],
                    data,
                }))
            }
            ExprKind::Index(base, ix) => {
                let b = self.eval(base)?;
                let mut idx = Vec::new();
                for i in ix {
                    match self.eval(i)? {
                        Val::Int(k) => idx.push((k, i.span)),
                        v => {
                            self.walker.err(
                                "E0209",
                                i.span,
                                format!("an index must be an integer, found `{}`", v.type_name()),
                                "not an integer",
                            );
                            return None;
                        }
                    }
                }
                self.index(b, &idx, e.span, base.span)
            }
            ExprKind::Call(f, args) => self.call(f, args, e.span),
        }
    }

    /// A name: a binding in scope, `pi`/`e`, or a measured value `qN`; E0201 otherwise,
    /// with the nearest name in scope.
    fn read_name(&mut self, n: &str, span: Span) -> Option<Val> {
        if let Some(b) = self.walker.lookup(n).cloned() {
            return match b {
                Bind::Val { val, decl } => {
                    self.walker.read_decls.insert(decl);
                    Some(val)
                }
                Bind::Def(_) => {
                    self.walker.err(
                        "E0203",
                        span,
                        format!("`{n}` is a def, not a value"),
                        "used as a value",
                    );
                    None
                }
                Bind::Poison => None,
            };
        }
        match n {
            "pi" => return Some(Val::Float(std::f64::consts::PI)),
            "e" if self.walker.input.dialect == Dialect::Cv => {
                return Some(Val::Float(std::f64::consts::E))
            }
            _ => {}
        }
        if let Some(m) = is_measured_name(n) {
            return Some(Val::Sym(Expr::Measured(m)));
        }
        let suggestion = suggest::nearest(n, self.walker.names_in_scope()).map(str::to_string);
        let mut diagnostic = Diagnostic::error("E0201", format!("unknown name `{n}`"))
            .with_primary(span, "not declared");
        if let Some(s) = suggestion {
            diagnostic = diagnostic.with_help(format!("did you mean `{s}`?"));
        } else if n == "e" {
            diagnostic =
                diagnostic.with_help("the constant `e` exists in `.cv` files only; write `exp(1)`");
        }
        self.walker.push(diagnostic);
        None
    }

    /// E0204 for arithmetic on a string or bool.
    fn numeric(&mut self, v: &Val, span: Span) -> Option<()> {
        match v {
            Val::Str(_) | Val::Bool(_) => {
                let t = v.type_name();
                self.walker.err(
                    "E0204",
                    span,
                    format!("arithmetic on a `{t}`"),
                    format!("`{t}` here"),
                );
                None
            }
            _ => Some(()),
        }
    }

    /// `-v`, elementwise over arrays; `-i64::MIN` becomes a float.
    fn unary_neg(&mut self, v: Val, span: Span) -> Option<Val> {
        Some(match v {
            Val::Int(i) => match i.checked_neg() {
                Some(x) => Val::Int(x),
                None => Val::Float(-(i as f64)),
            },
            Val::Float(f) => Val::Float(-f),
            Val::Complex(c) => Val::Complex(-c),
            Val::Sym(e) => Val::Sym(fold_neg(e)),
            Val::Arr(a) => {
                let mut data = Vec::new();
                for x in a.data {
                    data.push(self.unary_neg(x, span)?);
                }
                Val::Arr(Arr { data, ..a })
            }
            other => {
                self.numeric(&other, span)?;
                return None;
            }
        })
    }

    /// `x op y`, elementwise over equal-shaped arrays and broadcasting scalars.
    fn binary(&mut self, op: BinaryOp, x: Val, y: Val, span: Span) -> Option<Val> {
        match (x, y) {
            (Val::Arr(a), Val::Arr(b)) => {
                if a.shape != b.shape {
                    self.walker.err(
                        "E0206",
                        span,
                        format!("shapes {:?} and {:?} do not match", a.shape, b.shape),
                        "mismatched shapes",
                    );
                    return None;
                }
                let mut data = Vec::new();
                for (p, q) in a.data.into_iter().zip(b.data) {
                    data.push(self.binary(op, p, q, span)?);
                }
                Some(Val::Arr(Arr {
                    dtype: None,
                    shape: a.shape,
                    data,
                }))
            }
            (Val::Arr(a), s) => {
                let mut data = Vec::new();
                for p in a.data {
                    data.push(self.binary(op, p, s.clone(), span)?);
                }
                Some(Val::Arr(Arr {
                    dtype: None,
                    shape: a.shape,
                    data,
                }))
            }
            (s, Val::Arr(b)) => {
                let mut data = Vec::new();
                for q in b.data {
                    data.push(self.binary(op, s.clone(), q, span)?);
                }
                Some(Val::Arr(Arr {
                    dtype: None,
                    shape: b.shape,
                    data,
                }))
            }
            (x, y) => self.scalar_binary(op, x, y, span),
        }
    }

    /// `x op y` of two scalars: exact integer arithmetic while it does not overflow, complex
    /// when either side is, a folded expression when either side is symbolic; E0211 for an
    /// undefined real result (`0/0`).
    fn scalar_binary(&mut self, op: BinaryOp, x: Val, y: Val, span: Span) -> Option<Val> {
        self.numeric(&x, span)?;
        self.numeric(&y, span)?;
        if matches!(x, Val::Sym(_)) || matches!(y, Val::Sym(_)) {
            let a = self.walker.expr_of(&x, span)?;
            let b = self.walker.expr_of(&y, span)?;
            return Some(Val::Sym(fold_binary(op, a, b)));
        }
        if let (Val::Int(a), Val::Int(b)) = (&x, &y) {
            let (a, b) = (*a, *b);
            let r = match op {
                BinaryOp::Add => a.checked_add(b),
                BinaryOp::Sub => a.checked_sub(b),
                BinaryOp::Mul => a.checked_mul(b),
                BinaryOp::Div => None,
                BinaryOp::Pow => u32::try_from(b).ok().and_then(|e| a.checked_pow(e)),
            };
            if let Some(r) = r {
                return Some(Val::Int(r));
            }
        }
        if matches!(x, Val::Complex(_)) || matches!(y, Val::Complex(_)) {
            let a = as_complex(&x);
            let b = as_complex(&y);
            let r = match op {
                BinaryOp::Add => a + b,
                BinaryOp::Sub => a - b,
                BinaryOp::Mul => a * b,
                BinaryOp::Div => a / b,
                BinaryOp::Pow => a.powc(b),
            };
            return Some(Val::Complex(r));
        }
        let a = as_complex(&x).re;
        let b = as_complex(&y).re;
        let r = eval_expr(
            &Expr::Binary(op, Box::new(Expr::Const(a)), Box::new(Expr::Const(b))),
            &mut |_| f64::NAN,
        );
        if r.is_nan() && !a.is_nan() && !b.is_nan() {
            if op == BinaryOp::Pow {
                // a negative base to a fractional power: Blackbird (numpy) gives a complex value
                return Some(Val::Complex(
                    Complex64::new(a, 0.0).powc(Complex64::new(b, 0.0)),
                ));
            }
            self.walker.err(
                "E0211",
                span,
                "this arithmetic has no defined value",
                "undefined (e.g. 0/0)",
            );
            return None;
        }
        Some(Val::Float(r))
    }

    /// `b[i]` or `b[i, j]`: linear indices in `.xbb` and for 1-D arrays, `A[i]` a row of a
    /// 2-D array in `.cv`; E0208 out of bounds.
    fn index(&mut self, b: Val, idx: &[(i64, Span)], span: Span, base_span: Span) -> Option<Val> {
        let Val::Arr(a) = b else {
            let t = b.type_name();
            self.walker.err(
                "E0209",
                base_span,
                format!("a `{t}` cannot be indexed"),
                "not an array",
            );
            return None;
        };
        let nd = a.shape.len();
        let flat_len: usize = a.shape.iter().product();
        let check = |evaluator: &mut Self, k: i64, n: usize, sp: Span| -> Option<usize> {
            if k < 0 || k as u64 >= n as u64 {
                evaluator.walker.push(
                    Diagnostic::error(
                        "E0208",
                        format!("index {k} is out of bounds for length {n}"),
                    )
                    .with_primary(sp, format!("valid indices are 0..{}", n.saturating_sub(1)))
                    .with_note(format!("the array has shape {:?}", a.shape)),
                );
                return None;
            }
            Some(k as usize)
        };
        let linear =
            self.walker.input.dialect == Dialect::Xbb || nd == 1 || (nd == 2 && a.shape[0] == 1);
        match idx.len() {
            1 if linear => {
                let k = check(self, idx[0].0, flat_len, idx[0].1)?;
                Some(a.data[k].clone())
            }
            1 => {
                // `.cv`: A[i] of a 2-D array is row i
                let r = check(self, idx[0].0, a.shape[0], idx[0].1)?;
                let c = a.shape[1..].iter().product::<usize>();
                Some(Val::Arr(Arr {
                    dtype: a.dtype,
                    shape: a.shape[1..].to_vec(),
                    data: a.data[r * c..(r + 1) * c].to_vec(),
                }))
            }
            n if n == nd => {
                if self.walker.input.dialect == Dialect::Xbb {
                    self.walker.push(
                        Diagnostic::error("E0209", "`.xbb` arrays take one linear index")
                            .with_primary(span, "several indices")
                            .with_help("Blackbird indexes the flattened array: `A[row * columns + column]`; `.cv` files accept `A[i, j]`"),
                    );
                    return None;
                }
                let mut flat = 0usize;
                for ((k, sp), n) in idx.iter().zip(&a.shape) {
                    let k = check(self, *k, *n, *sp)?;
                    flat = flat * n + k;
                }
                Some(a.data[flat].clone())
            }
            n => {
                self.walker.err(
                    "E0209",
                    span,
                    format!(
                        "{n} indices for an array of {nd} dimension{}",
                        if nd == 1 { "" } else { "s" }
                    ),
                    "wrong number of indices",
                );
                None
            }
        }
    }

    /// `f(args)`: an observable inside an output, or one of the expression functions.
    fn call(&mut self, f: &ast::Ident, args: &[ast::Expr], span: Span) -> Option<Val> {
        let name = f.name.as_str();
        match name {
            "mean" | "var" | "norm" | "X" | "P" | "Quad" | "N"
                if self.walker.lookup(name).is_none() =>
            {
                return ObservableReader {
                    walker: self.walker,
                }
                .read(f, args, span);
            }
            _ => {}
        }
        let (Some(spec), Some(func)) = (functions::lookup(name), func_of(name)) else {
            let mut diagnostic = Diagnostic::error("E0210", format!("unknown function `{name}`"))
                .with_primary(f.span, "not a function");
            if let Some(s) = suggest::nearest(name, functions::names()) {
                diagnostic = diagnostic.with_help(format!("did you mean `{s}`?"));
            } else if gates::lookup(name).is_some() {
                diagnostic = diagnostic.with_note(format!(
                    "`{name}` is an operation: write `{name}(...) | modes` on its own line"
                ));
            }
            self.walker.push(diagnostic);
            return None;
        };
        let arity = spec.arity;
        if args.len() != arity {
            self.walker.err(
                "E0210",
                span,
                format!(
                    "`{name}` takes {arity} argument{}, found {}",
                    if arity == 1 { "" } else { "s" },
                    args.len()
                ),
                "wrong number of arguments",
            );
            return None;
        }
        let mut vals = Vec::new();
        for a in args {
            vals.push(self.eval(a)?);
        }
        self.apply(func, vals, span)
    }

    /// Applies a function, elementwise over arrays; complex where the real domain ends.
    fn apply(&mut self, func: Func, vals: Vec<Val>, span: Span) -> Option<Val> {
        // elementwise over arrays (broadcasting scalars)
        if let Some(shape) = vals.iter().find_map(|v| {
            if let Val::Arr(a) = v {
                Some(a.shape.clone())
            } else {
                None
            }
        }) {
            let n: usize = shape.iter().product();
            let mut data = Vec::new();
            for k in 0..n {
                let mut row = Vec::new();
                for v in &vals {
                    match v {
                        Val::Arr(a) if a.shape == shape => row.push(a.data[k].clone()),
                        Val::Arr(a) => {
                            self.walker.err(
                                "E0206",
                                span,
                                format!("shapes {:?} and {:?} do not match", shape, a.shape),
                                "mismatched shapes",
                            );
                            return None;
                        }
                        s => row.push(s.clone()),
                    }
                }
                data.push(self.apply(func, row, span)?);
            }
            return Some(Val::Arr(Arr {
                dtype: None,
                shape,
                data,
            }));
        }
        for v in &vals {
            self.numeric(v, span)?;
        }
        if vals.iter().any(|v| matches!(v, Val::Sym(_))) {
            let mut es = Vec::new();
            for v in &vals {
                es.push(self.walker.expr_of(v, span)?);
            }
            return Some(Val::Sym(fold_call(func, es)));
        }
        if vals.iter().any(|v| matches!(v, Val::Complex(_))) {
            if func == Func::Abs {
                // |z| is real, as numpy's `abs` of a complex number
                return Some(Val::Float(as_complex(&vals[0]).norm()));
            }
            if vals.len() == 1 {
                if let Some(z) = apply_complex(func, as_complex(&vals[0])) {
                    return Some(Val::Complex(z));
                }
            }
            self.walker.err(
                "E0204",
                span,
                format!("`{}` takes real arguments", func_name(func)),
                "complex argument",
            );
            return None;
        }
        let xs: Vec<f64> = vals.iter().map(|v| as_complex(v).re).collect();
        let r = func.apply_real(&xs);
        if r.is_nan() && xs.iter().all(|x| !x.is_nan()) {
            if xs.len() == 1 {
                if let Some(z) = apply_complex(func, Complex64::new(xs[0], 0.0)) {
                    // outside the real domain: Blackbird's numpy would give nan; we give the
                    // complex value and let the parameter's type check decide
                    return Some(Val::Complex(z));
                }
            }
            self.walker.err(
                "E0211",
                span,
                format!("`{}` is undefined here", func_name(func)),
                "outside the function's domain",
            );
            return None;
        }
        if func == Func::Sign
            || matches!(func, Func::Min | Func::Max | Func::Clip | Func::Abs)
                && vals.iter().all(|v| matches!(v, Val::Int(_)))
        {
            return Some(Val::Int(r as i64));
        }
        Some(Val::Float(r))
    }
}
