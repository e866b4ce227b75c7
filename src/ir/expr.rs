//! Utilities over IR expressions: evaluation with caller-given leaves, leaf visits, the
//! constant-folding constructors lowering builds expressions with, and function names.

use super::program::{pow_real, BinaryOp, Expr, Func};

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

/// `a op b`, folded to a constant when both sides are constants (with the same arithmetic
/// as [`eval_expr`], so folding and run-time evaluation agree to the bit).
pub fn fold_binary(op: BinaryOp, a: Expr, b: Expr) -> Expr {
    if let (Expr::Const(x), Expr::Const(y)) = (&a, &b) {
        let v = eval_expr(
            &Expr::Binary(op, Box::new(Expr::Const(*x)), Box::new(Expr::Const(*y))),
            &mut |_| f64::NAN,
        );
        return Expr::Const(v);
    }
    Expr::Binary(op, Box::new(a), Box::new(b))
}

/// `-a`, folded for a constant and cancelling a double negation.
pub fn fold_neg(a: Expr) -> Expr {
    match a {
        Expr::Const(x) => Expr::Const(-x),
        Expr::Neg(inner) => *inner,
        other => Expr::Neg(Box::new(other)),
    }
}

/// `f(args)`, folded to a constant when every argument is one.
pub fn fold_call(f: Func, args: Vec<Expr>) -> Expr {
    if args.iter().all(|a| matches!(a, Expr::Const(_))) {
        let v: Vec<f64> = args
            .iter()
            .map(|a| if let Expr::Const(c) = a { *c } else { f64::NAN })
            .collect();
        return Expr::Const(f.apply_real(&v));
    }
    Expr::Call(f, args)
}

/// The name a function is called by in `.cv` source.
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
