//! Lowering: AST -> flat IR `Program`. Evaluates the program at compile time: loops unrolled,
//! `def`s and includes expanded, lets inlined, constants folded; gate arguments become numbers
//! or real `Expr`s over inputs/params/free parameters/`qN`. The checks that need values (names
//! and scopes, types and shapes, indices in bounds, gate arity/kwargs/modes against the gate
//! table) happen here, during the one walk, so they see each unrolled iteration.

use super::program::*;
use crate::diag::Diagnostic;
use crate::sema::gates::{self, GateSpec, ModeCount, OpKind, ParamKind};
use crate::source::{FileId, SourceMap, Span};
use crate::syntax::ast::{
    self, BinOp as AstBin, DeclValue, ExprKind, LoopIter, OpArg, Stmt, StmtKind, TypeName,
};
use crate::syntax::{parse_expr_text, Dialect};
use num_complex::Complex64;
use std::collections::{HashMap, HashSet};
use std::rc::Rc;

/// Most ops plus loop iterations one program may unroll to (a guard against runaway loops).
pub const MAX_UNROLLED: usize = 100_000;
/// Deepest nesting of loop bodies and `def` expansions together.
pub const MAX_NESTING: usize = 16;
/// Largest expression (in nodes) a `let` or declaration may hold after inlining: inlined lets
/// can double in size per line, so this bounds the work (and memory) of adversarial files.
pub const MAX_EXPR_NODES: usize = 10_000;

/// Everything lowering needs: parsed files and where each `include` resolved to.
pub struct LowerInput<'a> {
    pub root: FileId,
    pub sources: &'a SourceMap,
    pub asts: &'a HashMap<FileId, ast::File>,
    /// The file an `include "..."` statement (keyed by the string's span) resolved to.
    pub includes: &'a HashMap<Span, FileId>,
    pub dialect: Dialect,
}

/// The result of lowering: a program (if no error stopped it) and every diagnostic found.
pub struct Lowered {
    pub program: Program,
    pub diagnostics: Vec<Diagnostic>,
    /// True when an error means `program` is incomplete.
    pub has_errors: bool,
    /// Declarations of variables, inputs, params and lets never read (for the unused lint).
    pub unused: Vec<(String, Span, &'static str)>,
}

/// A compile-time value during lowering.
#[derive(Clone, Debug, PartialEq)]
enum Val {
    Int(i64),
    Float(f64),
    Complex(Complex64),
    Bool(bool),
    Str(String),
    /// A real scalar depending on inputs, params, free parameters, `qN` or observables.
    Sym(Expr),
    Arr(Arr),
}

#[derive(Clone, Debug, PartialEq)]
struct Arr {
    dtype: Option<ScalarType>,
    shape: Vec<usize>,
    data: Vec<Val>,
}

impl Val {
    fn type_name(&self) -> &'static str {
        match self {
            Val::Int(_) => "int",
            Val::Float(_) => "float",
            Val::Complex(_) => "complex",
            Val::Bool(_) => "bool",
            Val::Str(_) => "str",
            Val::Sym(_) => "symbolic float",
            Val::Arr(_) => "array",
        }
    }
}

#[derive(Clone)]
enum Bind {
    Val {
        val: Val,
        decl: Span,
    },
    Def(Rc<DefInfo>),
    /// A name whose declaration had an error: uses stay silent (no cascade of E0201).
    Poison,
}

struct DefInfo {
    name: String,
    params: Vec<ast::Ident>,
    modes: Vec<ast::Ident>,
    body: Vec<Stmt>,
    span: Span,
}

struct L<'a> {
    inp: &'a LowerInput<'a>,
    diags: Vec<Diagnostic>,
    seen: HashSet<(&'static str, Span, String)>,
    scopes: Vec<HashMap<String, Bind>>,
    prog: Program,
    groups: Vec<Group>,
    next_group: usize,
    budget: usize,
    aborted: bool,
    used: HashSet<Span>,
    decls: Vec<(String, Span, &'static str)>,
    in_output: bool,
    /// Names of the defs being expanded (a repeat is recursion).
    def_stack: Vec<String>,
    include_stack: Vec<FileId>,
    measured: HashSet<usize>,
    has_errors: bool,
    header_done: bool,
}

/// Lowers the root file (and what it includes) to a `Program`.
pub fn lower(inp: &LowerInput) -> Lowered {
    let mut l = L {
        inp,
        diags: Vec::new(),
        seen: HashSet::new(),
        scopes: vec![HashMap::new()],
        prog: Program {
            name: String::new(),
            version: String::new(),
            target: None,
            program_type: None,
            modes: 0,
            cutoff: None,
            inputs: Vec::new(),
            params: Vec::new(),
            free_params: Vec::new(),
            outputs: Vec::new(),
            ops: Vec::new(),
        },
        groups: Vec::new(),
        next_group: 0,
        budget: MAX_UNROLLED,
        aborted: false,
        used: HashSet::new(),
        decls: Vec::new(),
        in_output: false,
        def_stack: Vec::new(),
        include_stack: vec![inp.root],
        measured: HashSet::new(),
        has_errors: false,
        header_done: false,
    };
    if let Some(file) = inp.asts.get(&inp.root) {
        l.stmts(&file.stmts, true);
    }
    l.finish();
    let unused = l
        .decls
        .iter()
        .filter(|(_, s, _)| !l.used.contains(s))
        .cloned()
        .collect();
    Lowered {
        has_errors: l.has_errors,
        program: l.prog,
        diagnostics: l.diags,
        unused,
    }
}

fn is_measured_name(name: &str) -> Option<usize> {
    let digits = name.strip_prefix('q')?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Functions and their arity (None: variadic handled per function).
fn func_of(name: &str, dialect: Dialect) -> Option<(Func, usize)> {
    let _ = dialect;
    Some(match name {
        "sqrt" => (Func::Sqrt, 1),
        "exp" => (Func::Exp, 1),
        "log" => (Func::Log, 1),
        "sin" => (Func::Sin, 1),
        "cos" => (Func::Cos, 1),
        "tan" => (Func::Tan, 1),
        "arcsin" => (Func::Arcsin, 1),
        "arccos" => (Func::Arccos, 1),
        "arctan" | "atan" => (Func::Arctan, 1),
        "sinh" => (Func::Sinh, 1),
        "cosh" => (Func::Cosh, 1),
        "tanh" => (Func::Tanh, 1),
        "arcsinh" => (Func::Arcsinh, 1),
        "arccosh" => (Func::Arccosh, 1),
        "arctanh" => (Func::Arctanh, 1),
        "abs" => (Func::Abs, 1),
        "sign" => (Func::Sign, 1),
        "atan2" => (Func::Atan2, 2),
        "pow" => (Func::Pow, 2),
        "min" => (Func::Min, 2),
        "max" => (Func::Max, 2),
        "clip" => (Func::Clip, 3),
        _ => return None,
    })
}

/// Names of every function callable in expressions (for suggestions and docs).
pub const FUNCTION_NAMES: &[&str] = &[
    "sqrt", "exp", "log", "sin", "cos", "tan", "arcsin", "arccos", "arctan", "sinh", "cosh",
    "tanh", "arcsinh", "arccosh", "arctanh", "atan", "atan2", "abs", "sign", "pow", "min", "max",
    "clip",
];

/// The `.cv`-only functions (not in Blackbird 0.5).
pub const CV_ONLY_FUNCTIONS: &[&str] =
    &["atan", "atan2", "abs", "sign", "pow", "min", "max", "clip"];

pub fn func_name(f: Func) -> &'static str {
    match f {
        Func::Sqrt => "sqrt",
        Func::Exp => "exp",
        Func::Log => "log",
        Func::Sin => "sin",
        Func::Cos => "cos",
        Func::Tan => "tan",
        Func::Arcsin => "arcsin",
        Func::Arccos => "arccos",
        Func::Arctan => "arctan",
        Func::Sinh => "sinh",
        Func::Cosh => "cosh",
        Func::Tanh => "tanh",
        Func::Arcsinh => "arcsinh",
        Func::Arccosh => "arccosh",
        Func::Arctanh => "arctanh",
        Func::Abs => "abs",
        Func::Sign => "sign",
        Func::Atan2 => "atan2",
        Func::Pow => "pow",
        Func::Min => "min",
        Func::Max => "max",
        Func::Clip => "clip",
    }
}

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

/// Evaluates an IR expression with `leaf` giving the value of inputs, params, free
/// parameters, measured values and observables.
pub fn eval_expr(e: &Expr, leaf: &mut dyn FnMut(&Expr) -> f64) -> f64 {
    match e {
        Expr::Const(c) => *c,
        Expr::Neg(a) => -eval_expr(a, leaf),
        Expr::Binary(op, a, b) => {
            let x = eval_expr(a, leaf);
            let y = eval_expr(b, leaf);
            match op {
                BinaryOp::Add => x + y,
                BinaryOp::Sub => x - y,
                BinaryOp::Mul => x * y,
                BinaryOp::Div => x / y,
                BinaryOp::Pow => pow_real(x, y),
            }
        }
        Expr::Call(f, args) => {
            let v: Vec<f64> = args.iter().map(|a| eval_expr(a, leaf)).collect();
            f.apply_real(&v)
        }
        other => leaf(other),
    }
}

/// Visits every leaf (non-arithmetic node) of an expression.
pub fn visit_leaves(e: &Expr, f: &mut dyn FnMut(&Expr)) {
    match e {
        Expr::Neg(a) => visit_leaves(a, f),
        Expr::Binary(_, a, b) => {
            visit_leaves(a, f);
            visit_leaves(b, f);
        }
        Expr::Call(_, args) => args.iter().for_each(|a| visit_leaves(a, f)),
        Expr::Const(_) => {}
        other => f(other),
    }
}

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

/// Writes an expression in `.cv` syntax (Python precedence), naming inputs and params as the
/// program declares them.
pub fn expr_to_string(e: &Expr, prog: &Program) -> String {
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
    fn wrap(e: &Expr, min: u8, prog: &Program) -> String {
        let s = expr_to_string(e, prog);
        if prec(e) < min {
            format!("({s})")
        } else {
            s
        }
    }
    match e {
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
        Expr::Neg(a) => format!("-{}", wrap(a, 4, prog)),
        Expr::Binary(op, a, b) => {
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
            if *op == BinaryOp::Pow || *op == BinaryOp::Mul || *op == BinaryOp::Div {
                format!("{}{sym}{}", wrap(a, lmin, prog), wrap(b, rmin, prog))
            } else {
                format!("{} {sym} {}", wrap(a, lmin, prog), wrap(b, rmin, prog))
            }
        }
        Expr::Call(f, args) => {
            let a: Vec<String> = args.iter().map(|x| expr_to_string(x, prog)).collect();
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
                ObservableKind::Quad(m, phi) => format!("{stat}(Quad({m}, {}))", format_f64(phi)),
                ObservableKind::Norm => "norm()".to_string(),
            }
        }
    }
}

/// Shortest round-trip spelling of a float, always with a `.` or exponent.
pub fn format_f64(x: f64) -> String {
    let s = format!("{x:?}");
    s
}

// ---- expression constructors that fold constants ----

fn c_bin(op: BinaryOp, a: Expr, b: Expr) -> Expr {
    if let (Expr::Const(x), Expr::Const(y)) = (&a, &b) {
        let v = eval_expr(
            &Expr::Binary(op, Box::new(Expr::Const(*x)), Box::new(Expr::Const(*y))),
            &mut |_| f64::NAN,
        );
        return Expr::Const(v);
    }
    Expr::Binary(op, Box::new(a), Box::new(b))
}

fn c_neg(a: Expr) -> Expr {
    match a {
        Expr::Const(x) => Expr::Const(-x),
        Expr::Neg(inner) => *inner,
        other => Expr::Neg(Box::new(other)),
    }
}

fn c_call(f: Func, args: Vec<Expr>) -> Expr {
    if args.iter().all(|a| matches!(a, Expr::Const(_))) {
        let v: Vec<f64> = args
            .iter()
            .map(|a| if let Expr::Const(c) = a { *c } else { f64::NAN })
            .collect();
        return Expr::Const(f.apply_real(&v));
    }
    Expr::Call(f, args)
}

impl<'a> L<'a> {
    fn push(&mut self, d: Diagnostic) {
        let key = (
            d.code,
            d.primary_span().unwrap_or_default(),
            d.message.clone(),
        );
        if self.seen.insert(key) {
            if d.is_error() {
                self.has_errors = true;
            }
            self.diags.push(d);
        }
    }

    fn err(
        &mut self,
        code: &'static str,
        span: Span,
        msg: impl Into<String>,
        label: impl Into<String>,
    ) {
        self.push(Diagnostic::error(code, msg).with_primary(span, label));
    }

    fn text(&self, span: Span) -> String {
        self.inp
            .sources
            .get(span.file)
            .and_then(|f| f.text.get(span.range()))
            .unwrap_or("")
            .to_string()
    }

    fn lookup(&self, name: &str) -> Option<&Bind> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    fn bind(&mut self, name: &str, b: Bind) {
        if let Some(s) = self.scopes.last_mut() {
            s.insert(name.to_string(), b);
        }
    }

    fn declare(&mut self, id: &ast::Ident, val: Val, what: &'static str) {
        if val_nodes(&val) > MAX_EXPR_NODES {
            self.aborted = true;
            self.err(
                "E0215",
                id.span,
                format!(
                    "`{}` is an expression of more than {MAX_EXPR_NODES} terms after inlining",
                    id.name
                ),
                "too large",
            );
            self.bind(&id.name, Bind::Poison);
            return;
        }
        if self.lookup(&id.name).is_some() && self.scopes.len() == 1 && what != "loop variable" {
            if let Some(Bind::Val { decl, .. }) = self.scopes[0].get(&id.name) {
                if *decl != id.span {
                    let prev = *decl;
                    self.push(
                        Diagnostic::error("E0202", format!("`{}` is declared twice", id.name))
                            .with_primary(id.span, "declared again here")
                            .with_secondary(prev, "first declared here"),
                    );
                }
            }
        }
        if id.name.starts_with('q') && what != "loop variable" {
            self.push(
                Diagnostic::warning("W0007", format!("name `{}` starts with `q`", id.name))
                    .with_primary(
                        id.span,
                        "Strawberry Fields reads `q` names as measured values",
                    )
                    .with_help("rename it so it does not start with `q`"),
            );
        }
        if !self.decls.iter().any(|(_, s, _)| *s == id.span) && what != "loop variable" {
            self.decls.push((id.name.clone(), id.span, what));
        }
        self.bind(&id.name, Bind::Val { val, decl: id.span });
    }

    fn spend(&mut self, span: Span) -> bool {
        if self.aborted {
            return false;
        }
        if self.budget == 0 {
            self.aborted = true;
            self.err(
                "E0302",
                span,
                format!("the program unrolls to more than {MAX_UNROLLED} operations and loop iterations"),
                "while unrolling this",
            );
            return false;
        }
        self.budget -= 1;
        true
    }

    // ---------------- statements ----------------

    fn stmts(&mut self, stmts: &[Stmt], top: bool) {
        for s in stmts {
            if self.aborted {
                return;
            }
            self.stmt(s, top);
        }
    }

    fn stmt(&mut self, s: &Stmt, top: bool) {
        match &s.kind {
            StmtKind::Name(id) => {
                if self.include_stack.len() == 1 {
                    self.header_order(s.span, "name");
                    self.prog.name = id.name.clone();
                }
            }
            StmtKind::Version(v, _) => {
                if self.include_stack.len() == 1 {
                    self.header_order(s.span, "version");
                    self.prog.version = v.clone();
                }
            }
            StmtKind::Target(name, opts) | StmtKind::Type(name, opts) => {
                let is_target = matches!(s.kind, StmtKind::Target(..));
                let mut options = Vec::new();
                for (k, v) in opts {
                    if let Some(val) = self.eval(v) {
                        if let Some(value) = self.value_of(val, v.span) {
                            options.push((k.name.clone(), value));
                        }
                    }
                }
                if is_target {
                    for (k, v) in &options {
                        if k == "cutoff_dim" {
                            match v {
                                Value::Int(n) if *n >= 1 => self.prog.cutoff = Some(*n as usize),
                                _ => {
                                    let sp = opts
                                        .iter()
                                        .find(|(kk, _)| kk.name == "cutoff_dim")
                                        .map(|(_, e)| e.span)
                                        .unwrap_or(s.span);
                                    self.err(
                                        "E0271",
                                        sp,
                                        "`cutoff_dim` must be a positive integer",
                                        "not a positive integer",
                                    );
                                }
                            }
                        }
                    }
                }
                let h = Header {
                    name: name.name.clone(),
                    options,
                };
                if self.include_stack.len() == 1 {
                    if is_target {
                        self.prog.target = Some(h);
                    } else {
                        self.prog.program_type = Some(h);
                    }
                }
            }
            StmtKind::Include(path, sp) => self.include(path, *sp),
            StmtKind::Decl {
                ty,
                array,
                name,
                shape,
                value,
            } => self.decl(*ty, *array, name, shape.as_deref(), value),
            StmtKind::Op { name, args, modes } => self.op(s, name, args.as_deref(), modes),
            StmtKind::For {
                ty,
                var,
                iter,
                body,
            } => self.for_loop(s, *ty, var, iter, body),
            StmtKind::Input { name, shape } => {
                self.not_in_block(top, s.span, "input");
                let Some(shape) = self.shape(shape) else {
                    self.bind(&name.name, Bind::Poison);
                    return;
                };
                let idx = self.prog.inputs.len();
                let n: usize = shape.iter().product();
                let data: Vec<Val> = (0..n)
                    .map(|i| {
                        Val::Sym(Expr::Input {
                            input: idx,
                            index: i,
                        })
                    })
                    .collect();
                let val = if shape.is_empty() {
                    Val::Sym(Expr::Input {
                        input: idx,
                        index: 0,
                    })
                } else {
                    Val::Arr(Arr {
                        dtype: Some(ScalarType::Float),
                        shape: shape.clone(),
                        data,
                    })
                };
                self.prog.inputs.push(InputDecl {
                    name: name.name.clone(),
                    shape,
                    span: s.span,
                });
                self.declare(name, val, "input");
            }
            StmtKind::Param { name, shape, init } => {
                self.not_in_block(top, s.span, "param");
                let (Some(shape), Some(init)) = (self.shape(shape), self.init(init)) else {
                    self.bind(&name.name, Bind::Poison);
                    return;
                };
                let idx = self.prog.params.len();
                let n: usize = shape.iter().product();
                let data: Vec<Val> = (0..n)
                    .map(|i| {
                        Val::Sym(Expr::Param {
                            param: idx,
                            index: i,
                        })
                    })
                    .collect();
                let val = if shape.is_empty() {
                    Val::Sym(Expr::Param {
                        param: idx,
                        index: 0,
                    })
                } else {
                    Val::Arr(Arr {
                        dtype: Some(ScalarType::Float),
                        shape: shape.clone(),
                        data,
                    })
                };
                self.prog.params.push(ParamDecl {
                    name: name.name.clone(),
                    shape,
                    init,
                    span: s.span,
                });
                self.declare(name, val, "param");
            }
            StmtKind::Let { name, value } => match self.eval(value) {
                Some(v) => self.declare(name, v, "let"),
                None => self.bind(&name.name, Bind::Poison),
            },
            StmtKind::Output { name, value } => {
                self.not_in_block(top, s.span, "output");
                self.in_output = true;
                let v = self.eval(value);
                self.in_output = false;
                let Some(v) = v else { return };
                let (shape, vals) = match v {
                    Val::Arr(a) => (a.shape, a.data),
                    other => (Vec::new(), vec![other]),
                };
                let mut elements = Vec::new();
                for x in vals {
                    match self.expr_of(&x, value.span) {
                        Some(e) => elements.push(e),
                        None => return,
                    }
                }
                for e in &elements {
                    self.note_free(e);
                }
                if self.prog.outputs.iter().any(|o| o.name == name.name) {
                    self.err(
                        "E0202",
                        name.span,
                        format!("output `{}` is declared twice", name.name),
                        "declared again here",
                    );
                }
                self.prog.outputs.push(OutputDecl {
                    name: name.name.clone(),
                    shape,
                    elements,
                    span: s.span,
                });
            }
            StmtKind::Def {
                name,
                params,
                modes,
                body,
            } => {
                self.not_in_block(top, s.span, "def");
                if gates::lookup(&name.name).is_some() {
                    self.err(
                        "E0232",
                        name.span,
                        format!(
                            "`def {}` would shadow the operation of that name",
                            name.name
                        ),
                        "an operation already has this name",
                    );
                    return;
                }
                let info = DefInfo {
                    name: name.name.clone(),
                    params: params.clone(),
                    modes: modes.clone(),
                    body: body.clone(),
                    span: name.span,
                };
                self.bind(&name.name, Bind::Def(Rc::new(info)));
            }
        }
    }

    fn header_order(&mut self, span: Span, what: &str) {
        if self.header_done {
            self.err(
                "E0107",
                span,
                format!("`{what}` must come before the program's statements"),
                "header line out of place",
            );
        }
    }

    fn not_in_block(&mut self, top: bool, span: Span, what: &str) {
        if !top {
            self.err(
                "E0108",
                span,
                format!("`{what}` is only allowed at the top level"),
                "inside a loop or def",
            );
        }
    }

    fn include(&mut self, path: &str, sp: Span) {
        let Some(fid) = self.inp.includes.get(&sp).copied() else {
            // the loader already reported why it is missing
            return;
        };
        if self.include_stack.contains(&fid) {
            self.err(
                "E0304",
                sp,
                format!("`{path}` includes itself (an include cycle)"),
                "cycle closes here",
            );
            return;
        }
        let Some(file) = self.inp.asts.get(&fid) else {
            return;
        };
        self.include_stack.push(fid);
        let was = self.header_done;
        self.stmts(&file.stmts, true);
        self.header_done = was;
        self.include_stack.pop();
    }

    fn shape(&mut self, dims: &[ast::Expr]) -> Option<Vec<usize>> {
        let mut out = Vec::new();
        for d in dims {
            match self.eval(d)? {
                Val::Int(n) if n >= 1 && n <= MAX_UNROLLED as i64 => out.push(n as usize),
                _ => {
                    self.err(
                        "E0212",
                        d.span,
                        "a shape must be positive integers",
                        "not a positive integer",
                    );
                    return None;
                }
            }
        }
        if out
            .iter()
            .try_fold(1usize, |a, &b| a.checked_mul(b))
            .map(|n| n > MAX_UNROLLED)
            .unwrap_or(true)
        {
            let sp = dims
                .first()
                .map(|d| d.span.join(dims[dims.len() - 1].span))
                .unwrap_or_default();
            self.err("E0212", sp, "this shape is too large", "too many elements");
            return None;
        }
        Some(out)
    }

    fn init(&mut self, init: &ast::Init) -> Option<ParamInit> {
        let mut args = Vec::new();
        for a in &init.args {
            let v = self.eval(a)?;
            match self.real_const(&v) {
                Some(x) => args.push(x),
                None => {
                    self.err(
                        "E0251",
                        a.span,
                        "initialiser arguments must be real constants",
                        "not a real constant",
                    );
                    return None;
                }
            }
        }
        let want = match init.name.name.as_str() {
            "zeros" => 0,
            "const" => 1,
            "normal" | "uniform" => 2,
            other => {
                let mut d = Diagnostic::error("E0250", format!("unknown initialiser `{other}`"))
                    .with_primary(init.name.span, "not an initialiser")
                    .with_help(
                        "use one of `zeros`, `const(v)`, `normal(mu, sigma)`, `uniform(lo, hi)`",
                    );
                if let Some(s) = nearest(other, &["zeros", "const", "normal", "uniform"]) {
                    d = d.with_note(format!("did you mean `{s}`?"));
                }
                self.push(d);
                return None;
            }
        };
        if args.len() != want {
            self.err(
                "E0251",
                init.span,
                format!(
                    "`{}` takes {want} argument{}, found {}",
                    init.name.name,
                    if want == 1 { "" } else { "s" },
                    args.len()
                ),
                "wrong number of arguments",
            );
            return None;
        }
        Some(match init.name.name.as_str() {
            "zeros" => ParamInit::Zeros,
            "const" => ParamInit::Const(args[0]),
            "normal" => {
                if args[1] < 0.0 {
                    self.err(
                        "E0251",
                        init.span,
                        "`normal` needs sigma >= 0",
                        "negative sigma",
                    );
                    return None;
                }
                ParamInit::Normal {
                    mean: args[0],
                    std: args[1],
                }
            }
            _ => {
                if args[0] > args[1] {
                    self.err("E0251", init.span, "`uniform` needs lo <= hi", "lo > hi");
                    return None;
                }
                ParamInit::Uniform {
                    low: args[0],
                    high: args[1],
                }
            }
        })
    }

    fn real_const(&self, v: &Val) -> Option<f64> {
        match v {
            Val::Int(i) => Some(*i as f64),
            Val::Float(f) => Some(*f),
            _ => None,
        }
    }

    fn decl(
        &mut self,
        ty: TypeName,
        array: bool,
        name: &ast::Ident,
        shape: Option<&[ast::Expr]>,
        value: &DeclValue,
    ) {
        if !self.decl_inner(ty, array, name, shape, value) {
            self.bind(&name.name, Bind::Poison);
        }
    }

    /// False when the declaration had an error.
    fn decl_inner(
        &mut self,
        ty: TypeName,
        array: bool,
        name: &ast::Ident,
        shape: Option<&[ast::Expr]>,
        value: &DeclValue,
    ) -> bool {
        let dtype = scalar_type(ty);
        let val = match value {
            DeclValue::Rows(rows) => {
                let mut data = Vec::new();
                let mut cols = None;
                for (row, sp) in rows {
                    if let Some(c) = cols {
                        if c != row.len() {
                            self.err(
                                "E0206",
                                *sp,
                                format!("this row has {} values, the first row {c}", row.len()),
                                "row of a different length",
                            );
                            return false;
                        }
                    }
                    cols = Some(row.len());
                    for e in row {
                        let v = self.eval(e);
                        let Some(v) = v else { return false };
                        let Some(v) = self.convert(v, ty, e.span) else {
                            return false;
                        };
                        data.push(v);
                    }
                }
                let shp = vec![rows.len(), cols.unwrap_or(0)];
                Val::Arr(Arr {
                    dtype: Some(dtype),
                    shape: shp,
                    data,
                })
            }
            DeclValue::Expr(e) => {
                let Some(v) = self.eval(e) else { return false };
                match v {
                    Val::Arr(a) => {
                        let mut data = Vec::new();
                        for x in a.data {
                            let Some(x) = self.convert(x, ty, e.span) else {
                                return false;
                            };
                            data.push(x);
                        }
                        Val::Arr(Arr {
                            dtype: Some(dtype),
                            shape: a.shape,
                            data,
                        })
                    }
                    other if array => {
                        let Some(x) = self.convert(other, ty, e.span) else {
                            return false;
                        };
                        Val::Arr(Arr {
                            dtype: Some(dtype),
                            shape: vec![1, 1],
                            data: vec![x],
                        })
                    }
                    other => match self.convert(other, ty, e.span) {
                        Some(x) => x,
                        None => return false,
                    },
                }
            }
        };
        if let (Val::Arr(a), false) = (&val, array) {
            self.err(
                "E0205",
                name.span,
                format!(
                    "`{}` is declared `{}` but its value is an array",
                    name.name,
                    ty.as_str()
                ),
                "write `array` after the type",
            );
            let _ = a;
            return false;
        }
        if let Some(sh) = shape {
            let Some(declared) = self.shape(sh) else {
                return false;
            };
            if let Val::Arr(a) = &val {
                let n: usize = a.shape.iter().product();
                let m: usize = declared.iter().product();
                if n != m
                    || (declared.len() == a.shape.len()
                        && declared != a.shape
                        && declared.len() != 1)
                {
                    self.err(
                        "E0207",
                        name.span,
                        format!(
                            "`{}` is declared with shape {:?} but its value has shape {:?}",
                            name.name, declared, a.shape
                        ),
                        "shape mismatch",
                    );
                    return false;
                }
            }
        }
        self.declare(name, val, "variable");
        true
    }

    /// Converts a value to a declared scalar type (§3: `int n = 5/2` truncates in `.xbb`,
    /// is an error in `.cv`).
    fn convert(&mut self, v: Val, ty: TypeName, span: Span) -> Option<Val> {
        let bad = |l: &mut Self, v: &Val| {
            l.err(
                "E0205",
                span,
                format!(
                    "expected a value of type `{}`, found `{}`",
                    ty.as_str(),
                    v.type_name()
                ),
                "wrong type",
            );
            None
        };
        match (ty, v) {
            (TypeName::Int, Val::Int(i)) => Some(Val::Int(i)),
            (TypeName::Int, Val::Float(f)) => {
                if f.fract() == 0.0 && f.abs() < 9.0e15 {
                    Some(Val::Int(f as i64))
                } else if self.inp.dialect == Dialect::Xbb && f.is_finite() && f.abs() < 9.0e15 {
                    Some(Val::Int(f.trunc() as i64))
                } else {
                    self.push(
                        Diagnostic::error("E0205", format!("`{f:?}` is not an integer"))
                            .with_primary(span, "declared `int`")
                            .with_note("`.xbb` files truncate silently; `.cv` files refuse"),
                    );
                    None
                }
            }
            (TypeName::Float, Val::Int(i)) => Some(Val::Float(i as f64)),
            (TypeName::Float, v @ (Val::Float(_) | Val::Sym(_))) => Some(v),
            (TypeName::Complex, Val::Int(i)) => Some(Val::Complex(Complex64::new(i as f64, 0.0))),
            (TypeName::Complex, Val::Float(f)) => Some(Val::Complex(Complex64::new(f, 0.0))),
            (TypeName::Complex, v @ Val::Complex(_)) => Some(v),
            (TypeName::Bool, v @ Val::Bool(_)) => Some(v),
            (TypeName::Str, v @ Val::Str(_)) => Some(v),
            (_, v) => bad(self, &v),
        }
    }

    fn for_loop(
        &mut self,
        s: &Stmt,
        ty: Option<TypeName>,
        var: &ast::Ident,
        iter: &LoopIter,
        body: &[Stmt],
    ) {
        let values: Vec<Val> = match iter {
            LoopIter::Range(r) => {
                let (a, b, c) = &**r;
                let mut ints = Vec::new();
                for e in [Some(a), Some(b), c.as_ref()].into_iter().flatten() {
                    match self.eval(e) {
                        Some(Val::Int(i)) => ints.push(i),
                        Some(v) => {
                            self.err(
                                "E0240",
                                e.span,
                                format!("a loop range needs integers, found `{}`", v.type_name()),
                                "not an integer",
                            );
                            return;
                        }
                        None => return,
                    }
                }
                let (start, stop) = (ints[0], ints[1]);
                let step = ints.get(2).copied().unwrap_or(1);
                if step == 0 {
                    let sp = c.as_ref().map(|e| e.span).unwrap_or(s.span);
                    self.err("E0240", sp, "a loop step cannot be zero", "zero step");
                    return;
                }
                let count = if step > 0 {
                    (stop.saturating_sub(start)).max(0).saturating_add(step - 1) / step
                } else {
                    (start.saturating_sub(stop))
                        .max(0)
                        .saturating_add(-step - 1)
                        / -step
                };
                if count as u64 > self.budget as u64 {
                    self.aborted = true;
                    self.err(
                        "E0302",
                        s.span,
                        format!("this loop runs {count} times, more than the program may unroll ({MAX_UNROLLED})"),
                        "too many iterations",
                    );
                    return;
                }
                (0..count).map(|k| Val::Int(start + k * step)).collect()
            }
            LoopIter::List(items) => {
                let mut v = Vec::new();
                for e in items {
                    match self.eval(e) {
                        Some(x) => v.push(x),
                        None => return,
                    }
                }
                v
            }
        };
        if self.groups.len() >= MAX_NESTING {
            self.aborted = true;
            self.err(
                "E0302",
                s.span,
                format!("loops and defs are nested more than {MAX_NESTING} deep"),
                "too deeply nested",
            );
            return;
        }
        for v in values {
            if !self.spend(s.span) {
                return;
            }
            let v = match ty {
                Some(t) => match self.convert(v, t, var.span) {
                    Some(v) => v,
                    None => return,
                },
                None => v,
            };
            let label = format!("for {} = {}", var.name, self.val_text(&v));
            let id = self.next_group;
            self.next_group += 1;
            self.groups.push(Group { id, label });
            self.scopes.push(HashMap::new());
            self.bind(
                &var.name,
                Bind::Val {
                    val: v,
                    decl: var.span,
                },
            );
            self.stmts(body, false);
            self.scopes.pop();
            self.groups.pop();
            if self.aborted {
                return;
            }
        }
    }

    fn val_text(&self, v: &Val) -> String {
        match v {
            Val::Int(i) => i.to_string(),
            Val::Float(f) => format_f64(*f),
            Val::Complex(c) => format!("{}{:+}j", c.re, c.im),
            Val::Bool(b) => {
                if *b {
                    "True".into()
                } else {
                    "False".into()
                }
            }
            Val::Str(s) => format!("\"{s}\""),
            Val::Sym(e) => expr_to_string(e, &self.prog),
            Val::Arr(a) => format!("array{:?}", a.shape),
        }
    }

    fn mode_list(&mut self, modes: &[ast::Expr]) -> Option<Vec<(usize, Span)>> {
        let mut out = Vec::new();
        let mut ok = true;
        for m in modes {
            match self.eval(m) {
                Some(Val::Int(i)) if (0..1_000_000).contains(&i) => out.push((i as usize, m.span)),
                Some(Val::Arr(a))
                    if a.shape.len() == 1
                        && a.data.iter().all(|x| matches!(x, Val::Int(i) if *i >= 0)) =>
                {
                    for x in a.data {
                        if let Val::Int(i) = x {
                            out.push((i as usize, m.span));
                        }
                    }
                }
                Some(Val::Int(i)) => {
                    self.err(
                        "E0227",
                        m.span,
                        format!("mode {i} is out of range"),
                        "modes are integers from 0",
                    );
                    ok = false;
                }
                Some(v) => {
                    self.err(
                        "E0227",
                        m.span,
                        format!(
                            "a mode must be a non-negative integer, found `{}`",
                            v.type_name()
                        ),
                        "not a mode",
                    );
                    ok = false;
                }
                None => ok = false,
            }
        }
        for (k, (m, sp)) in out.iter().enumerate() {
            if let Some((_, first)) = out[..k].iter().find(|(x, _)| x == m) {
                let (sp, first) = (*sp, *first);
                self.push(
                    Diagnostic::error("E0228", format!("mode {m} appears twice in one operation"))
                        .with_primary(sp, "repeated here")
                        .with_secondary(first, "first here"),
                );
                ok = false;
                break;
            }
        }
        ok.then_some(out)
    }

    fn op(&mut self, s: &Stmt, name: &ast::Ident, args: Option<&[OpArg]>, modes: &[ast::Expr]) {
        self.header_done = true;
        if !self.spend(s.span) {
            return;
        }
        match self.lookup(&name.name).cloned() {
            Some(Bind::Def(def)) => {
                self.expand_def(s, &def, args, modes);
                return;
            }
            Some(Bind::Poison) => return,
            _ => {}
        }
        let spec = gates::lookup(&name.name);
        let mode_list = self.mode_list(modes);
        let Some(spec) = spec else {
            let mut d = Diagnostic::error("E0229", format!("unknown operation `{}`", name.name))
                .with_primary(name.span, "not an operation or def");
            if let Some(g) = gates::suggest(&name.name) {
                d = d.with_help(format!("did you mean `{g}`?"));
            } else if let Some(f) = nearest(&name.name, &self.def_names()) {
                d = d.with_help(format!("did you mean `{f}`?"));
            }
            self.push(d);
            // evaluate the arguments anyway, for their own errors
            for a in args.unwrap_or(&[]) {
                let e = match a {
                    OpArg::Positional(e) | OpArg::Keyword(_, e) => e,
                };
                self.eval(e);
            }
            return;
        };
        let Some(mode_list) = mode_list else { return };
        let (ok_args, kwargs) = self.op_args(spec, name, args, s.span);
        let n = mode_list.len();
        let ok_modes = match spec.modes {
            ModeCount::Exactly(k) => n == k,
            ModeCount::AtLeast(k) => n >= k,
        };
        if !ok_modes {
            let want = match spec.modes {
                ModeCount::Exactly(k) => format!("{k}"),
                ModeCount::AtLeast(k) => format!("at least {k}"),
            };
            let sp = modes
                .first()
                .map(|m| m.span.join(modes[modes.len() - 1].span))
                .unwrap_or(s.span);
            self.err(
                "E0226",
                sp,
                format!(
                    "`{}` acts on {want} mode{}, found {n}",
                    name.name,
                    if want == "1" { "" } else { "s" }
                ),
                format!("{n} mode{}", if n == 1 { "" } else { "s" }),
            );
            return;
        }
        self.backend_check(spec, name);
        let Some(args_v) = ok_args else { return };
        let Some(kwargs) = kwargs else { return };
        let modes: Vec<usize> = mode_list.iter().map(|(m, _)| *m).collect();
        if matches!(
            spec.kind,
            OpKind::Gate | OpKind::Channel | OpKind::Decomposition
        ) {
            if let Some(m) = modes.iter().find(|m| self.measured.contains(m)) {
                let m = *m;
                self.push(
                    Diagnostic::warning(
                        "W0005",
                        format!("`{}` acts on mode {m} after it was measured", name.name),
                    )
                    .with_primary(s.span, "after a measurement")
                    .with_note(
                        "a measured mode holds the post-measurement state; prepare it again first",
                    ),
                );
            }
        }
        if spec.kind == OpKind::Measurement {
            self.measured.extend(modes.iter().copied());
        } else if spec.kind == OpKind::Preparation {
            for m in &modes {
                self.measured.remove(m);
            }
        }
        for a in args_v.iter().chain(kwargs.iter().map(|(_, a)| a)) {
            if let Arg::Expr(e) = a {
                self.note_free(e);
            }
        }
        self.prog.ops.push(Op {
            name: name.name.clone(),
            args: args_v,
            kwargs,
            modes,
            has_parens: args.is_some(),
            span: s.span,
            groups: self.groups.clone(),
        });
    }

    fn def_names(&self) -> Vec<&str> {
        let mut v = Vec::new();
        for sc in &self.scopes {
            for (k, b) in sc {
                if matches!(b, Bind::Def(_)) {
                    v.push(k.as_str());
                }
            }
        }
        v
    }

    fn backend_check(&mut self, spec: &GateSpec, name: &ast::Ident) {
        let Some(t) = &self.prog.target else { return };
        let b = spec.backends;
        let ok = match t.name.as_str() {
            "fock" => b.fock,
            "gaussian" => b.gaussian,
            "bosonic" => b.bosonic,
            "tf" => b.tf,
            _ => return, // compiler targets (gbs, simulon_gaussian, ...) are not backends
        };
        if !ok {
            let tn = t.name.clone();
            self.push(
                Diagnostic::error(
                    "E0230",
                    format!("`{}` is not supported by the `{tn}` backend", name.name),
                )
                .with_primary(name.span, format!("not available on `{tn}`"))
                .with_note("the `target` line picks the backend"),
            );
        }
    }

    fn note_free(&mut self, e: &Expr) {
        let mut names = Vec::new();
        visit_leaves(e, &mut |x| {
            if let Expr::Free(n) = x {
                names.push(n.clone());
            }
        });
        for n in names {
            if !self.prog.free_params.contains(&n) {
                self.prog.free_params.push(n);
            }
        }
    }

    /// Binds an operation's arguments to the gate table's parameters and converts them.
    #[allow(clippy::type_complexity)]
    fn op_args(
        &mut self,
        spec: &GateSpec,
        name: &ast::Ident,
        args: Option<&[OpArg]>,
        span: Span,
    ) -> (Option<Vec<Arg>>, Option<Vec<(String, Arg)>>) {
        let Some(args) = args else {
            if !spec.allows_no_parens() {
                let req: Vec<&str> = spec
                    .params
                    .iter()
                    .filter(|p| p.default.is_none())
                    .map(|p| p.name)
                    .collect();
                self.push(
                    Diagnostic::error("E0225", format!("`{}` needs arguments", name.name))
                        .with_primary(name.span, "written without parentheses")
                        .with_help(format!(
                            "give its required parameters: `{}({})`",
                            name.name,
                            req.join(", ")
                        ))
                        .with_note(
                            "only operations whose parameters all have defaults may omit `( )`",
                        ),
                );
                return (None, None);
            }
            return (Some(Vec::new()), Some(Vec::new()));
        };
        let mut ok = true;
        let mut given: Vec<Option<Span>> = vec![None; spec.params.len()];
        let mut pos = Vec::new();
        let mut kw = Vec::new();
        let mut seen_kw = false;
        for (i, a) in args.iter().enumerate() {
            match a {
                OpArg::Positional(e) => {
                    if seen_kw {
                        if ok {
                            self.err(
                                "E0223",
                                e.span,
                                "a positional argument after a keyword argument",
                                "move it before the keywords",
                            );
                        }
                        ok = false;
                        continue;
                    }
                    let kind = spec.params.get(i).map(|p| p.kind);
                    if i >= spec.params.len() && i < spec.max_positional() {
                        // Strawberry Fields' writer adds this argument (e.g. Fouriergate's
                        // fixed angle); Blackbird keeps it, SF's constructor would refuse it
                        self.push(
                            Diagnostic::warning("W0009", format!("`{}` takes no argument here; Strawberry Fields' writer adds it", name.name))
                                .with_primary(e.span, "extra argument kept as written")
                                .with_note(signature(spec))
                                .with_help("remove it: Strawberry Fields' own loader rejects this argument"),
                        );
                        match self.arg(e, None) {
                            Some(a) => pos.push(a),
                            None => ok = false,
                        }
                        continue;
                    }
                    if i >= spec.params.len() {
                        let extra = match (args.get(spec.max_positional()), args.last()) {
                            (
                                Some(OpArg::Positional(a) | OpArg::Keyword(_, a)),
                                Some(OpArg::Positional(b) | OpArg::Keyword(_, b)),
                            ) => a.span.join(b.span),
                            _ => e.span,
                        };
                        ok = false;
                        if i > spec.max_positional() {
                            continue;
                        }
                        self.push(
                            Diagnostic::error(
                                "E0220",
                                format!(
                                    "`{}` takes at most {} argument{}, found {}",
                                    name.name,
                                    spec.params.len(),
                                    if spec.params.len() == 1 { "" } else { "s" },
                                    args.len()
                                ),
                            )
                            .with_primary(extra, "extra arguments")
                            .with_note(signature(spec)),
                        );
                        continue;
                    }
                    given[i] = Some(e.span);
                    match self.arg(e, kind) {
                        Some(a) => pos.push(a),
                        None => ok = false,
                    }
                }
                OpArg::Keyword(k, e) => {
                    seen_kw = true;
                    let Some(pi) = spec.params.iter().position(|p| p.name == k.name) else {
                        let names: Vec<&str> = spec.params.iter().map(|p| p.name).collect();
                        let mut d = Diagnostic::error(
                            "E0222",
                            format!("`{}` has no parameter `{}`", name.name, k.name),
                        )
                        .with_primary(k.span, "unknown keyword")
                        .with_note(signature(spec));
                        if let Some(s) = nearest(&k.name, &names) {
                            d = d.with_help(format!("did you mean `{s}`?"));
                        }
                        self.push(d);
                        ok = false;
                        continue;
                    };
                    if let Some(prev) = given[pi] {
                        self.push(
                            Diagnostic::error(
                                "E0223",
                                format!("parameter `{}` is given twice", k.name),
                            )
                            .with_primary(k.span, "given again here")
                            .with_secondary(prev, "first given here"),
                        );
                        ok = false;
                        continue;
                    }
                    given[pi] = Some(k.span);
                    match self.arg(e, Some(spec.params[pi].kind)) {
                        Some(a) => kw.push((k.name.clone(), a)),
                        None => ok = false,
                    }
                }
            }
        }
        let missing: Vec<&str> = spec
            .params
            .iter()
            .zip(&given)
            .filter(|(p, g)| p.default.is_none() && g.is_none())
            .map(|(p, _)| p.name)
            .collect();
        if !missing.is_empty() && ok {
            self.push(
                Diagnostic::error(
                    "E0221",
                    format!(
                        "`{}` is missing required argument{} `{}`",
                        name.name,
                        if missing.len() == 1 { "" } else { "s" },
                        missing.join("`, `")
                    ),
                )
                .with_primary(span, "missing arguments")
                .with_note(signature(spec)),
            );
            ok = false;
        }
        if ok {
            (Some(pos), Some(kw))
        } else {
            (None, None)
        }
    }

    /// One argument: evaluates it, reads quoted numbers, converts to an IR `Arg`.
    fn arg(&mut self, e: &ast::Expr, kind: Option<ParamKind>) -> Option<Arg> {
        let mut v = self.eval(e)?;
        if let (Val::Str(s), false) = (&v, kind == Some(ParamKind::Str)) {
            if let Some(q) = self.quoted(s, e.span) {
                v = q;
            }
        }
        let bad = |l: &mut Self, what: &str, v: &Val| {
            l.err(
                "E0224",
                e.span,
                format!("expected {what}, found `{}`", v.type_name()),
                "wrong type of argument",
            );
            None
        };
        match (kind, &v) {
            (Some(ParamKind::Str), Val::Str(_)) | (None, _) => {}
            (Some(ParamKind::Str), other) => return bad(self, "a string", other),
            (Some(ParamKind::Array), Val::Arr(_)) => {}
            (Some(ParamKind::Array), other @ (Val::Str(_) | Val::Bool(_))) => {
                return bad(self, "an array", other)
            }
            (Some(ParamKind::Real | ParamKind::Complex | ParamKind::Int), other @ Val::Str(_)) => {
                return bad(self, "a number", other)
            }
            (Some(ParamKind::Real), other @ Val::Complex(_)) => {
                return bad(self, "a real number", other)
            }
            (Some(ParamKind::Bool), other @ (Val::Str(_) | Val::Arr(_))) => {
                return bad(self, "`True` or `False`", other)
            }
            _ => {}
        }
        match v {
            Val::Sym(x) => Some(Arg::Expr(x)),
            other => self.value_of(other, e.span).map(Arg::Value),
        }
    }

    /// A string argument of a numeric parameter: Strawberry Fields writes numbers and free
    /// parameters in quotes (`"0.5*pi"`, `"{a}**2"`); read it as what it means and warn.
    fn quoted(&mut self, s: &str, span: Span) -> Option<Val> {
        let offset = span.start as usize + 1;
        let e = parse_expr_text(span.file, s, offset, self.inp.dialect)?;
        if !only_constant_names(&e) {
            return None;
        }
        let v = self.eval(&e)?;
        let clean = s.trim();
        self.push(
            Diagnostic::warning(
                "W0001",
                format!("quoted value `\"{s}\"` is read as `{clean}`"),
            )
            .with_primary(span, "a number or expression in quotes")
            .with_help(format!("write `{clean}` without quotes")),
        );
        Some(v)
    }

    fn value_of(&mut self, v: Val, span: Span) -> Option<Value> {
        Some(match v {
            Val::Int(i) => Value::Int(i),
            Val::Float(f) => Value::Float(f),
            Val::Complex(c) => Value::Complex(c),
            Val::Bool(b) => Value::Bool(b),
            Val::Str(s) => Value::Str(s),
            Val::Arr(a) => {
                let mut data = Vec::new();
                let mut inferred = ScalarType::Int;
                for x in &a.data {
                    let c = match x {
                        Val::Int(i) => Complex64::new(*i as f64, 0.0),
                        Val::Float(f) => {
                            if inferred == ScalarType::Int {
                                inferred = ScalarType::Float;
                            }
                            Complex64::new(*f, 0.0)
                        }
                        Val::Complex(c) => {
                            inferred = ScalarType::Complex;
                            *c
                        }
                        Val::Bool(b) => Complex64::new(if *b { 1.0 } else { 0.0 }, 0.0),
                        _ => {
                            self.err(
                                "E0224",
                                span,
                                "an array argument must hold numbers known at compile time",
                                "symbolic or nested array",
                            );
                            return None;
                        }
                    };
                    data.push(c);
                }
                Value::Array(Array {
                    dtype: a.dtype.unwrap_or(inferred),
                    shape: a.shape,
                    data,
                })
            }
            Val::Sym(_) => {
                self.err(
                    "E0213",
                    span,
                    "this value must be known at compile time",
                    "depends on inputs or params",
                );
                return None;
            }
        })
    }

    fn expr_of(&mut self, v: &Val, span: Span) -> Option<Expr> {
        match v {
            Val::Int(i) => Some(Expr::Const(*i as f64)),
            Val::Float(f) => Some(Expr::Const(*f)),
            Val::Bool(b) => Some(Expr::Const(if *b { 1.0 } else { 0.0 })),
            Val::Sym(e) => Some(e.clone()),
            Val::Complex(c) if c.im == 0.0 => Some(Expr::Const(c.re)),
            other => {
                let t = other.type_name();
                self.err(
                    "E0204",
                    span,
                    format!("expected a real number, found `{t}`"),
                    format!("`{t}` here"),
                );
                None
            }
        }
    }

    fn expand_def(
        &mut self,
        s: &Stmt,
        def: &Rc<DefInfo>,
        args: Option<&[OpArg]>,
        modes: &[ast::Expr],
    ) {
        if self.def_stack.contains(&def.name) {
            self.push(
                Diagnostic::error(
                    "E0301",
                    format!("`{}` expands itself without end", def.name),
                )
                .with_primary(s.span, "uses itself here")
                .with_secondary(def.span, "defined here")
                .with_note(format!(
                    "expanding: {} -> {}",
                    self.def_stack.join(" -> "),
                    def.name
                )),
            );
            self.aborted = true;
            return;
        }
        if self.groups.len() >= MAX_NESTING {
            self.aborted = true;
            self.err(
                "E0302",
                s.span,
                format!("loops and defs are nested more than {MAX_NESTING} deep"),
                "too deeply nested",
            );
            return;
        }
        let args = args.unwrap_or(&[]);
        let mut vals = Vec::new();
        for a in args {
            match a {
                OpArg::Positional(e) => match self.eval(e) {
                    Some(v) => vals.push(v),
                    None => return,
                },
                OpArg::Keyword(k, _) => {
                    self.err(
                        "E0222",
                        k.span,
                        format!("`{}` takes no keyword arguments", def.name),
                        "keyword argument",
                    );
                    return;
                }
            }
        }
        if vals.len() != def.params.len() {
            self.push(
                Diagnostic::error(
                    "E0231",
                    format!(
                        "`{}` takes {} argument{}, found {}",
                        def.name,
                        def.params.len(),
                        if def.params.len() == 1 { "" } else { "s" },
                        vals.len()
                    ),
                )
                .with_primary(s.span, "wrong number of arguments")
                .with_secondary(def.span, "defined here"),
            );
            return;
        }
        let Some(ml) = self.mode_list(modes) else {
            return;
        };
        if ml.len() != def.modes.len() {
            let sp = modes
                .first()
                .map(|m| m.span.join(modes[modes.len() - 1].span))
                .unwrap_or(s.span);
            self.push(
                Diagnostic::error(
                    "E0226",
                    format!(
                        "`{}` acts on {} modes, found {}",
                        def.name,
                        def.modes.len(),
                        ml.len()
                    ),
                )
                .with_primary(sp, "wrong number of modes")
                .with_secondary(def.span, "defined here"),
            );
            return;
        }
        let id = self.next_group;
        self.next_group += 1;
        let label = self.text(s.span);
        self.groups.push(Group { id, label });
        // a def body sees the top-level names plus its own parameters (lexical scope)
        let saved: Vec<HashMap<String, Bind>> = self.scopes.drain(1..).collect();
        self.scopes.push(HashMap::new());
        for (p, v) in def.params.iter().zip(vals) {
            self.bind(
                &p.name,
                Bind::Val {
                    val: v,
                    decl: p.span,
                },
            );
        }
        for (m, (k, _)) in def.modes.iter().zip(&ml) {
            self.bind(
                &m.name,
                Bind::Val {
                    val: Val::Int(*k as i64),
                    decl: m.span,
                },
            );
        }
        self.def_stack.push(def.name.clone());
        let body = def.body.clone();
        self.stmts(&body, false);
        self.def_stack.pop();
        self.scopes.truncate(1);
        self.scopes.extend(saved);
        self.groups.pop();
    }

    fn finish(&mut self) {
        let mut max_mode: Option<usize> = None;
        for op in &self.prog.ops {
            for &m in &op.modes {
                max_mode = Some(max_mode.map_or(m, |x: usize| x.max(m)));
            }
        }
        for o in &self.prog.outputs {
            for e in &o.elements {
                visit_leaves(e, &mut |x| {
                    if let Expr::Observable(ob) = x {
                        let m = match ob.kind {
                            ObservableKind::X(m)
                            | ObservableKind::P(m)
                            | ObservableKind::N(m)
                            | ObservableKind::Quad(m, _) => Some(m),
                            ObservableKind::Norm => None,
                        };
                        if let Some(m) = m {
                            max_mode = Some(max_mode.map_or(m, |y: usize| y.max(m)));
                        }
                    }
                });
            }
        }
        self.prog.modes = max_mode.map_or(0, |m| m + 1);
    }

    // ---------------- expressions ----------------

    fn eval(&mut self, e: &ast::Expr) -> Option<Val> {
        match &e.kind {
            ExprKind::Int(i) => Some(Val::Int(*i)),
            ExprKind::Float(f) => Some(Val::Float(*f)),
            ExprKind::Complex { re, im, .. } => Some(Val::Complex(Complex64::new(*re, *im))),
            ExprKind::Str(s) => Some(Val::Str(s.clone())),
            ExprKind::Bool(b) => Some(Val::Bool(*b)),
            ExprKind::Free(n) => Some(Val::Sym(Expr::Free(n.clone()))),
            ExprKind::Error => None,
            ExprKind::Name(n) => self.name(n, e.span),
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
                                self.err(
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
                            self.err(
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

    fn name(&mut self, n: &str, span: Span) -> Option<Val> {
        if let Some(b) = self.lookup(n).cloned() {
            return match b {
                Bind::Val { val, decl } => {
                    self.used.insert(decl);
                    Some(val)
                }
                Bind::Def(_) => {
                    self.err(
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
            "e" if self.inp.dialect == Dialect::Cv => return Some(Val::Float(std::f64::consts::E)),
            _ => {}
        }
        if let Some(m) = is_measured_name(n) {
            return Some(Val::Sym(Expr::Measured(m)));
        }
        let mut candidates: Vec<String> = Vec::new();
        for sc in &self.scopes {
            candidates.extend(sc.keys().cloned());
        }
        let refs: Vec<&str> = candidates.iter().map(|s| s.as_str()).collect();
        let mut d = Diagnostic::error("E0201", format!("unknown name `{n}`"))
            .with_primary(span, "not declared");
        if let Some(s) = nearest(n, &refs) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else if n == "e" {
            d = d.with_help("the constant `e` exists in `.cv` files only; write `exp(1)`");
        }
        self.push(d);
        None
    }

    fn numeric(&mut self, v: &Val, span: Span) -> Option<()> {
        match v {
            Val::Str(_) | Val::Bool(_) => {
                let t = v.type_name();
                self.err(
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

    fn unary_neg(&mut self, v: Val, span: Span) -> Option<Val> {
        Some(match v {
            Val::Int(i) => match i.checked_neg() {
                Some(x) => Val::Int(x),
                None => Val::Float(-(i as f64)),
            },
            Val::Float(f) => Val::Float(-f),
            Val::Complex(c) => Val::Complex(-c),
            Val::Sym(e) => Val::Sym(c_neg(e)),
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

    fn binary(&mut self, op: BinaryOp, x: Val, y: Val, span: Span) -> Option<Val> {
        match (x, y) {
            (Val::Arr(a), Val::Arr(b)) => {
                if a.shape != b.shape {
                    self.err(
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

    fn scalar_binary(&mut self, op: BinaryOp, x: Val, y: Val, span: Span) -> Option<Val> {
        self.numeric(&x, span)?;
        self.numeric(&y, span)?;
        if matches!(x, Val::Sym(_)) || matches!(y, Val::Sym(_)) {
            let a = self.expr_of(&x, span)?;
            let b = self.expr_of(&y, span)?;
            return Some(Val::Sym(c_bin(op, a, b)));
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
            self.err(
                "E0211",
                span,
                "this arithmetic has no defined value",
                "undefined (e.g. 0/0)",
            );
            return None;
        }
        Some(Val::Float(r))
    }

    fn index(&mut self, b: Val, idx: &[(i64, Span)], span: Span, base_span: Span) -> Option<Val> {
        let Val::Arr(a) = b else {
            let t = b.type_name();
            self.err(
                "E0209",
                base_span,
                format!("a `{t}` cannot be indexed"),
                "not an array",
            );
            return None;
        };
        let nd = a.shape.len();
        let flat_len: usize = a.shape.iter().product();
        let check = |l: &mut Self, k: i64, n: usize, sp: Span| -> Option<usize> {
            if k < 0 || k as u64 >= n as u64 {
                l.push(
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
        let linear = self.inp.dialect == Dialect::Xbb || nd == 1 || (nd == 2 && a.shape[0] == 1);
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
                if self.inp.dialect == Dialect::Xbb {
                    self.push(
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
                self.err(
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

    fn call(&mut self, f: &ast::Ident, args: &[ast::Expr], span: Span) -> Option<Val> {
        let name = f.name.as_str();
        match name {
            "mean" | "var" | "norm" | "X" | "P" | "Quad" | "N" if self.lookup(name).is_none() => {
                return self.observable(f, args, span);
            }
            _ => {}
        }
        let Some((func, arity)) = func_of(name, self.inp.dialect) else {
            let mut d = Diagnostic::error("E0210", format!("unknown function `{name}`"))
                .with_primary(f.span, "not a function");
            if let Some(s) = nearest(name, FUNCTION_NAMES) {
                d = d.with_help(format!("did you mean `{s}`?"));
            } else if gates::lookup(name).is_some() {
                d = d.with_note(format!(
                    "`{name}` is an operation: write `{name}(...) | modes` on its own line"
                ));
            }
            self.push(d);
            return None;
        };
        if args.len() != arity {
            self.err(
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
                            self.err(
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
                es.push(self.expr_of(v, span)?);
            }
            return Some(Val::Sym(c_call(func, es)));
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
            self.err(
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
            self.err(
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

    fn observable(&mut self, f: &ast::Ident, args: &[ast::Expr], span: Span) -> Option<Val> {
        if !self.in_output {
            self.push(
                Diagnostic::error(
                    "E0214",
                    format!(
                        "`{}(...)` is an observable: only outputs may use it",
                        f.name
                    ),
                )
                .with_primary(span, "outside an `output`")
                .with_help("write it in an `output NAME = ...` line"),
            );
            return None;
        }
        match f.name.as_str() {
            "norm" => {
                if !args.is_empty() {
                    self.err(
                        "E0214",
                        span,
                        "`norm()` takes no arguments",
                        "arguments given",
                    );
                    return None;
                }
                Some(Val::Sym(Expr::Observable(Observable {
                    stat: Stat::Mean,
                    kind: ObservableKind::Norm,
                })))
            }
            "mean" | "var" => {
                let stat = if f.name == "mean" {
                    Stat::Mean
                } else {
                    Stat::Var
                };
                let inner = match args {
                    [a] => a,
                    _ => {
                        self.err(
                            "E0214",
                            span,
                            format!("`{}` takes one observable", f.name),
                            "expected one argument",
                        );
                        return None;
                    }
                };
                let ExprKind::Call(g, gargs) = &inner.kind else {
                    self.push(
                        Diagnostic::error("E0214", format!("`{}` needs an observable: `X(m)`, `P(m)`, `Quad(m, phi)` or `N(m)`", f.name))
                            .with_primary(inner.span, "not an observable"),
                    );
                    return None;
                };
                let want = if g.name == "Quad" { 2 } else { 1 };
                if !matches!(g.name.as_str(), "X" | "P" | "Quad" | "N") || gargs.len() != want {
                    self.push(
                        Diagnostic::error("E0214", format!("`{}` needs an observable: `X(m)`, `P(m)`, `Quad(m, phi)` or `N(m)`", f.name))
                            .with_primary(inner.span, "not an observable"),
                    );
                    return None;
                }
                let m = match self.eval(&gargs[0])? {
                    Val::Int(m) if (0..1_000_000).contains(&m) => m as usize,
                    v => {
                        self.err(
                            "E0227",
                            gargs[0].span,
                            format!(
                                "a mode must be a non-negative integer, found `{}`",
                                v.type_name()
                            ),
                            "not a mode",
                        );
                        return None;
                    }
                };
                let kind = match g.name.as_str() {
                    "X" => ObservableKind::X(m),
                    "P" => ObservableKind::P(m),
                    "N" => ObservableKind::N(m),
                    _ => {
                        let v = self.eval(&gargs[1])?;
                        match self.real_const(&v) {
                            Some(phi) => ObservableKind::Quad(m, phi),
                            None => {
                                self.err(
                                    "E0213",
                                    gargs[1].span,
                                    "the angle of `Quad` must be a real constant",
                                    "not a constant",
                                );
                                return None;
                            }
                        }
                    }
                };
                Some(Val::Sym(Expr::Observable(Observable { stat, kind })))
            }
            other => {
                self.push(
                    Diagnostic::error(
                        "E0214",
                        format!("`{other}(...)` must be inside `mean(...)` or `var(...)`"),
                    )
                    .with_primary(span, "bare observable")
                    .with_help(format!("write `mean({})`", self.text(span))),
                );
                None
            }
        }
    }
}

/// Node count of a value's expressions, stopping early past the limit.
fn val_nodes(v: &Val) -> usize {
    fn count(e: &Expr, n: &mut usize) {
        if *n > MAX_EXPR_NODES {
            return;
        }
        *n += 1;
        match e {
            Expr::Neg(a) => count(a, n),
            Expr::Binary(_, a, b) => {
                count(a, n);
                count(b, n);
            }
            Expr::Call(_, args) => args.iter().for_each(|a| count(a, n)),
            _ => {}
        }
    }
    let mut n = 0;
    match v {
        Val::Sym(e) => count(e, &mut n),
        Val::Arr(a) => {
            for x in &a.data {
                if let Val::Sym(e) = x {
                    count(e, &mut n);
                }
                if n > MAX_EXPR_NODES {
                    break;
                }
            }
        }
        _ => {}
    }
    n
}

fn as_complex(v: &Val) -> Complex64 {
    match v {
        Val::Int(i) => Complex64::new(*i as f64, 0.0),
        Val::Float(f) => Complex64::new(*f, 0.0),
        Val::Complex(c) => *c,
        _ => Complex64::new(f64::NAN, 0.0),
    }
}

fn scalar_type(t: TypeName) -> ScalarType {
    match t {
        TypeName::Int => ScalarType::Int,
        TypeName::Float => ScalarType::Float,
        TypeName::Complex => ScalarType::Complex,
        TypeName::Str => ScalarType::Str,
        TypeName::Bool => ScalarType::Bool,
    }
}

/// True when an expression (from a quoted string) names only constants, functions, free
/// parameters and `qN` — so reading it cannot pick up a user's variable.
fn only_constant_names(e: &ast::Expr) -> bool {
    match &e.kind {
        ExprKind::Name(n) => n == "pi" || is_measured_name(n).is_some(),
        ExprKind::Neg(a) | ExprKind::Pos(a) => only_constant_names(a),
        ExprKind::Binary(_, a, b) => only_constant_names(a) && only_constant_names(b),
        ExprKind::Call(f, args) => {
            FUNCTION_NAMES.contains(&f.name.as_str()) && args.iter().all(only_constant_names)
        }
        ExprKind::Index(..)
        | ExprKind::List(_)
        | ExprKind::Str(_)
        | ExprKind::Bool(_)
        | ExprKind::Error => false,
        _ => true,
    }
}

/// "name(p1, p2=default, ...)" for notes.
fn signature(spec: &GateSpec) -> String {
    let ps: Vec<String> = spec
        .params
        .iter()
        .map(|p| match p.default {
            None => p.name.to_string(),
            Some(d) => format!("{}={}", p.name, default_text(d)),
        })
        .collect();
    format!("signature: `{}({})`", spec.name, ps.join(", "))
}

fn default_text(d: gates::DefaultValue) -> String {
    match d {
        gates::DefaultValue::Real(x) => format_f64(x),
        gates::DefaultValue::Int(i) => i.to_string(),
        gates::DefaultValue::Bool(b) => {
            if b {
                "True".into()
            } else {
                "False".into()
            }
        }
        gates::DefaultValue::Str(s) => format!("\"{s}\""),
        gates::DefaultValue::None => "None".into(),
    }
}

/// Levenshtein distance (for "did you mean").
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The closest candidate within a third of the name's length (at least 1 edit).
pub fn nearest<'c>(name: &str, candidates: &[&'c str]) -> Option<&'c str> {
    let limit = (name.chars().count() / 3).max(1);
    candidates
        .iter()
        .map(|c| (edit_distance(&name.to_lowercase(), &c.to_lowercase()), *c))
        .filter(|(d, c)| *d <= limit && *c != name)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

// ---------------- output forms of a lowered program (`cvc lower`) ----------------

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

fn arg_json(a: &Arg, prog: &Program) -> serde_json::Value {
    match a {
        Arg::Value(v) => value_json(v),
        Arg::Expr(e) => serde_json::json!({"expr": expr_to_string(e, prog)}),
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

/// `{"name","modes","cutoff","inputs","params","outputs","ops":[{"op","args","kwargs","modes"}]}`.
pub fn program_json(prog: &Program) -> serde_json::Value {
    use serde_json::json;
    let ops: Vec<serde_json::Value> = prog
        .ops
        .iter()
        .map(|op| {
            let mut o = serde_json::Map::new();
            o.insert("op".into(), json!(op.name));
            if op.has_parens {
                o.insert(
                    "args".into(),
                    op.args.iter().map(|a| arg_json(a, prog)).collect(),
                );
                let kw: serde_json::Map<String, serde_json::Value> = op
                    .kwargs
                    .iter()
                    .map(|(k, a)| (k.clone(), arg_json(a, prog)))
                    .collect();
                o.insert("kwargs".into(), serde_json::Value::Object(kw));
            }
            o.insert("modes".into(), json!(op.modes));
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
    json!({
        "name": prog.name,
        "version": prog.version,
        "target": prog.target.as_ref().map(|t| json!({"name": t.name, "options": t.options.iter().map(|(k, v)| (k.clone(), value_json(v))).collect::<serde_json::Map<_, _>>()})),
        "type": prog.program_type.as_ref().map(|t| json!({"name": t.name, "options": t.options.iter().map(|(k, v)| (k.clone(), value_json(v))).collect::<serde_json::Map<_, _>>()})),
        "modes": prog.modes,
        "cutoff": prog.cutoff,
        "inputs": prog.inputs.iter().map(|i| json!({"name": i.name, "shape": i.shape})).collect::<Vec<_>>(),
        "params": prog.params.iter().map(|p| json!({"name": p.name, "shape": p.shape, "init": init_json(&p.init)})).collect::<Vec<_>>(),
        "free_params": prog.free_params,
        "outputs": prog.outputs.iter().map(|o| json!({"name": o.name, "shape": o.shape, "elements": o.elements.iter().map(|e| expr_to_string(e, prog)).collect::<Vec<_>>()})).collect::<Vec<_>>(),
        "ops": ops,
    })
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

/// A readable listing: header, declarations, then one op per line (loop/def groups indented).
pub fn program_text(prog: &Program) -> String {
    use std::fmt::Write as _;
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
    let mut last: Vec<usize> = Vec::new();
    for (k, op) in prog.ops.iter().enumerate() {
        let ids: Vec<usize> = op.groups.iter().map(|g| g.id).collect();
        for (d, g) in op.groups.iter().enumerate() {
            if last.get(d) != Some(&g.id) {
                let _ = writeln!(s, "{}# {}", "  ".repeat(d), g.label);
            }
        }
        last = ids;
        let args: Vec<String> = op
            .args
            .iter()
            .map(|a| match a {
                Arg::Value(v) => value_text(v),
                Arg::Expr(e) => expr_to_string(e, prog),
            })
            .chain(op.kwargs.iter().map(|(kk, a)| {
                format!(
                    "{kk}={}",
                    match a {
                        Arg::Value(v) => value_text(v),
                        Arg::Expr(e) => expr_to_string(e, prog),
                    }
                )
            }))
            .collect();
        let modes: Vec<String> = op.modes.iter().map(|m| m.to_string()).collect();
        let call = if op.has_parens {
            format!("{}({})", op.name, args.join(", "))
        } else {
            op.name.clone()
        };
        let _ = writeln!(
            s,
            "{}{k:4}  {call} | [{}]",
            "  ".repeat(op.groups.len()),
            modes.join(", ")
        );
    }
    for o in &prog.outputs {
        let el: Vec<String> = o.elements.iter().map(|e| expr_to_string(e, prog)).collect();
        if o.shape.is_empty() {
            let _ = writeln!(s, "output {} = {}", o.name, el.join(", "));
        } else {
            let _ = writeln!(s, "output {} = [{}]", o.name, el.join(", "));
        }
    }
    s
}
