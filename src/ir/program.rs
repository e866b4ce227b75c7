//! The IR: a flat, loop-free `Program` of gate operations — the contract between the compiler
//! (syntax, sema, lower) and the simulator/tape. The AST never reaches the simulator.
//!
//! Loops are unrolled, `def`s and includes expanded and constants folded. A gate argument is
//! either a plain [`Value`] (numbers, strings, arrays) or a real-valued [`Expr`] over the
//! program's inputs, trainable params, free `{parameters}` and measured values `qN`.

use crate::source::Span;
use num_complex::Complex64;
use std::sync::Arc;

/// A whole lowered circuit.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    pub name: String,
    pub version: String,
    /// `target NAME (options)`, e.g. `fock` with `cutoff_dim=16`.
    pub target: Option<Header>,
    /// `type NAME (options)`, e.g. `tdm` programs.
    pub program_type: Option<Header>,
    /// Number of modes: max mode index used + 1 (Blackbird files carry no register size).
    pub modes: usize,
    /// Fock cutoff from `target ... (cutoff_dim=N)`, if given.
    pub cutoff: Option<usize>,
    pub inputs: Vec<InputDecl>,
    pub params: Vec<ParamDecl>,
    /// Names of free `{parameters}`, in order of first appearance.
    pub free_params: Vec<String>,
    pub outputs: Vec<OutputDecl>,
    pub ops: Vec<Op>,
}

/// A `target` or `type` header line.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub name: String,
    pub options: Vec<(String, Value)>,
}

/// `input NAME[shape]`: values set by the caller on every evaluation (never differentiated).
#[derive(Clone, Debug, PartialEq)]
pub struct InputDecl {
    pub name: String,
    /// Empty for a scalar.
    pub shape: Vec<usize>,
    pub span: Span,
}

/// `param NAME[shape] ~ init`: trainable parameters. The flat parameter vector of a program is
/// the concatenation of all params in declaration order, each row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamDecl {
    pub name: String,
    /// Empty for a scalar.
    pub shape: Vec<usize>,
    pub init: ParamInit,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamInit {
    Zeros,
    Const(f64),
    Normal { mean: f64, std: f64 },
    Uniform { low: f64, high: f64 },
}

/// `output NAME = expr`: a scalar (shape `[]`) or a vector of scalar expressions whose leaves
/// may be [`Observable`]s.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputDecl {
    pub name: String,
    /// Empty for a scalar; `[n]` for a vector of `n` elements.
    pub shape: Vec<usize>,
    /// Row-major elements (one for a scalar).
    pub elements: Vec<Expr>,
    pub span: Span,
}

/// One gate, preparation, channel, measurement or decomposition applied to modes.
#[derive(Clone, Debug, PartialEq)]
pub struct Op {
    /// Canonical operation name as in the gate table (`Dgate`, `MeasureX`, ...); an alias
    /// such as `Vac` is kept as written so the op list matches Blackbird's.
    pub name: String,
    pub args: Vec<Arg>,
    pub kwargs: Vec<(String, Arg)>,
    pub modes: Vec<usize>,
    /// False for the alias form without parentheses (`MeasureX | 0`).
    pub has_parens: bool,
    /// Where the statement is in the source (inside an unrolled loop or `def`, the statement
    /// in its body).
    pub span: Span,
    /// The loop iterations and `def` expansions this op came from, outermost first (empty at
    /// top level). Ops from the same iteration / expansion share a group `id`; the circuit
    /// drawer frames each group.
    pub groups: Vec<Group>,
    /// Set on a channel the noise pass inserted ([`crate::ir::noise::apply`]); `None` for
    /// every op written in the file.
    pub inserted: Option<Inserted>,
}

/// Why the noise pass ([`crate::ir::noise::apply`]) inserted an op.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// `loss` with `loss_per = gate`.
    GateLoss,
    /// `loss` with `loss_per = layer`.
    LayerLoss,
    /// `detector_efficiency < 1`.
    Detector,
}

impl Cause {
    pub fn label(self) -> &'static str {
        match self {
            Cause::GateLoss => "loss per gate",
            Cause::LayerLoss => "loss per layer",
            Cause::Detector => "detector efficiency",
        }
    }
}

/// The mark of an op the noise pass inserted: why, and the index (in the program after the
/// pass, as `cvc lower` numbers it) of the op it follows (`None`: a detector channel on a mode
/// no op touched).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Inserted {
    pub cause: Cause,
    pub after: Option<usize>,
}

/// One unrolled loop iteration or one `def` expansion.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Group {
    /// Unique within a program.
    pub id: usize,
    /// Human-readable, e.g. `for l = 0` or `layer(0.1) | [0, 1]`.
    pub label: String,
}

/// A gate argument.
#[derive(Clone, Debug, PartialEq)]
pub enum Arg {
    /// Known at compile time.
    Value(Value),
    /// Depends on inputs, params, free parameters or measured values.
    Expr(Expr),
}

/// A compile-time value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Int(i64),
    Float(f64),
    Complex(Complex64),
    Bool(bool),
    Str(String),
    Array(Array),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarType {
    Int,
    Float,
    Complex,
    Bool,
    Str,
}

/// A 2-D (or 1-D) array, row-major. Integer, float and bool arrays are widened to complex
/// storage only if `dtype` is complex; otherwise `data` holds the real values in `re`.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    pub dtype: ScalarType,
    pub shape: Vec<usize>,
    pub data: Vec<Complex64>,
}

/// A real-valued scalar expression: a DAG, not a tree. A `let` (or declaration) with a
/// symbolic value is one [`Expr::Let`] node that every use shares, so a chain of lets each
/// using the one before stays linear in size however often each is used; the walkers
/// ([`crate::ir::expr::fold_dag`]) visit each shared node once, with an explicit stack, so
/// a chain of any depth neither blows up nor overflows the call stack.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    Const(f64),
    /// Element `index` (flat, row-major) of `Program::inputs[input]`.
    Input {
        input: usize,
        index: usize,
    },
    /// Element `index` (flat, row-major) of `Program::params[param]`.
    Param {
        param: usize,
        index: usize,
    },
    /// A free `{name}` parameter, bound at run time.
    Free(String),
    /// `qN`: the outcome of a measurement on mode N (feed-forward).
    Measured(usize),
    Neg(Box<Expr>),
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
    Call(Func, Vec<Expr>),
    /// Only in outputs: an expectation value of the final state.
    Observable(Observable),
    /// A named value computed once and referenced by every use (a `let` or declaration).
    Let(Arc<SharedExpr>),
}

/// The value of a `let` (or a declaration) shared by its uses: its name (for listings) and
/// its expression, whose own `Let` leaves are earlier declarations.
pub struct SharedExpr {
    pub name: String,
    pub expr: Expr,
}

impl SharedExpr {
    /// A shared node named `name` holding `expr`.
    pub fn new(name: impl Into<String>, expr: Expr) -> Arc<SharedExpr> {
        Arc::new(SharedExpr {
            name: name.into(),
            expr,
        })
    }
}

/// Debug output names the let rather than expanding it (an expansion can be exponential).
impl std::fmt::Debug for SharedExpr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "let {}", self.name)
    }
}

/// The same node, or the same name over an equal expression.
impl PartialEq for SharedExpr {
    fn eq(&self, other: &Self) -> bool {
        std::ptr::eq(self, other) || (self.name == other.name && self.expr == other.expr)
    }
}

/// Dropping a long chain of lets one by one from a work list: the derived (recursive) drop
/// would use one stack frame per let and overflow on a chain of many thousands.
impl Drop for SharedExpr {
    fn drop(&mut self) {
        let mut work = vec![std::mem::replace(&mut self.expr, Expr::Const(0.0))];
        while let Some(e) = work.pop() {
            match e {
                Expr::Neg(a) => work.push(*a),
                Expr::Binary(_, a, b) => {
                    work.push(*a);
                    work.push(*b);
                }
                Expr::Call(_, args) => work.extend(args),
                Expr::Let(s) => {
                    // the last holder takes the expression out, so the node drops flat
                    if let Ok(mut inner) = Arc::try_unwrap(s) {
                        work.push(std::mem::replace(&mut inner.expr, Expr::Const(0.0)));
                    }
                }
                _ => {}
            }
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

/// Functions callable in expressions: Blackbird's 15 and the `.cv` additions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Func {
    Sqrt,
    Exp,
    Log,
    Sin,
    Cos,
    Tan,
    Arcsin,
    Arccos,
    Arctan,
    Sinh,
    Cosh,
    Tanh,
    Arcsinh,
    Arccosh,
    Arctanh,
    Abs,
    Sign,
    Atan2,
    Pow,
    Min,
    Max,
    Clip,
}

impl Func {
    /// The real value of the function at `args` (NaN outside the real domain): the one
    /// definition that constant folding (`ir::lower`) and the tape (`ir::tape`) share, so a
    /// folded constant and a value computed at run time agree to the bit. NumPy's conventions:
    /// `sign(0) = 0` (NaN stays NaN), `min`/`max` keep the first argument on a tie,
    /// `clip(x, lo, hi) = min(max(x, lo), hi)` (so `hi` wins when `lo > hi`), and integer
    /// powers of negative bases are real ([`pow_real`]).
    pub fn apply_real(self, args: &[f64]) -> f64 {
        let arg = |i: usize| args.get(i).copied().unwrap_or(f64::NAN);
        let (x, y) = (arg(0), arg(1));
        match self {
            Func::Sqrt => x.sqrt(),
            Func::Exp => x.exp(),
            Func::Log => x.ln(),
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Arcsin => x.asin(),
            Func::Arccos => x.acos(),
            Func::Arctan => x.atan(),
            Func::Sinh => x.sinh(),
            Func::Cosh => x.cosh(),
            Func::Tanh => x.tanh(),
            Func::Arcsinh => x.asinh(),
            Func::Arccosh => x.acosh(),
            Func::Arctanh => x.atanh(),
            Func::Abs => x.abs(),
            Func::Sign => {
                if x > 0.0 {
                    1.0
                } else if x < 0.0 {
                    -1.0
                } else if x == 0.0 {
                    0.0
                } else {
                    x
                }
            }
            Func::Atan2 => x.atan2(y),
            Func::Pow => pow_real(x, y),
            Func::Min => min_real(x, y),
            Func::Max => max_real(x, y),
            Func::Clip => min_real(max_real(x, y), arg(2)),
        }
    }
}

/// Real power `x^y`; integer exponents via `powi` so negative bases work as in Python.
pub fn pow_real(x: f64, y: f64) -> f64 {
    if y.fract() == 0.0 && y.abs() < 1024.0 {
        x.powi(y as i32)
    } else {
        x.powf(y)
    }
}

/// `min(x, y)`, `x` on a tie (and when `y` is NaN: comparisons with NaN are false).
fn min_real(x: f64, y: f64) -> f64 {
    if y < x {
        y
    } else {
        x
    }
}

/// `max(x, y)`, `x` on a tie.
fn max_real(x: f64, y: f64) -> f64 {
    if y > x {
        y
    } else {
        x
    }
}

/// `mean(...)` / `var(...)` of a quadrature, photon number, or the squared norm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observable {
    pub stat: Stat,
    pub kind: ObservableKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stat {
    Mean,
    Var,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObservableKind {
    /// x quadrature of a mode (hbar = 2).
    X(usize),
    /// p quadrature of a mode.
    P(usize),
    /// x_phi = cos(phi) x + sin(phi) p of a mode.
    Quad(usize, f64),
    /// Photon number of a mode.
    N(usize),
    /// Squared norm (trace) of the truncated state; only with `Stat::Mean`.
    Norm,
}

impl Program {
    /// Total number of trainable real parameters (length of the flat parameter vector).
    pub fn param_count(&self) -> usize {
        self.params
            .iter()
            .map(|p| p.shape.iter().product::<usize>())
            .sum()
    }

    /// Offset of `params[param]` in the flat parameter vector.
    pub fn param_offset(&self, param: usize) -> usize {
        self.params[..param]
            .iter()
            .map(|p| p.shape.iter().product::<usize>())
            .sum()
    }

    /// Total number of real input values.
    pub fn input_count(&self) -> usize {
        self.inputs
            .iter()
            .map(|p| p.shape.iter().product::<usize>())
            .sum()
    }

    /// Offset of `inputs[input]` in the flat input vector.
    pub fn input_offset(&self, input: usize) -> usize {
        self.inputs[..input]
            .iter()
            .map(|p| p.shape.iter().product::<usize>())
            .sum()
    }
}
