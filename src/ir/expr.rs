//! Utilities over IR expressions: evaluation with caller-given leaves, leaf visits, the
//! constant-folding constructors lowering builds expressions with, and function names.

use super::program::{pow_real, BinaryOp, Expr, Func, SharedExpr};
use std::collections::HashMap;
use std::convert::Infallible;
use std::sync::Arc;

/// The values a walk has computed for shared nodes ([`Expr::Let`]), keyed by the node's
/// address; each entry holds the node, so the address cannot be reused while it is kept.
#[derive(Clone, Debug)]
pub struct SharedMemo<T> {
    map: HashMap<usize, (Arc<SharedExpr>, T)>,
}

impl<T> Default for SharedMemo<T> {
    fn default() -> Self {
        SharedMemo {
            map: HashMap::new(),
        }
    }
}

impl<T: Clone> SharedMemo<T> {
    /// The value computed for a shared node, if any.
    pub fn get(&self, s: &Arc<SharedExpr>) -> Option<&T> {
        self.map.get(&(Arc::as_ptr(s) as usize)).map(|(_, v)| v)
    }

    fn insert(&mut self, s: &Arc<SharedExpr>, v: T) {
        self.map.insert(Arc::as_ptr(s) as usize, (Arc::clone(s), v));
    }
}

/// What [`fold_dag`] calls at each node: the node and its children's values.
pub type NodeFn<'f, T, E> = dyn FnMut(&Expr, &[T]) -> Result<T, E> + 'f;

/// One step of [`fold_dag`]'s work list.
enum Step<'a> {
    Enter(&'a Expr),
    Exit(&'a Expr),
}

/// Post-order fold over an expression DAG with an explicit work list: `f` gets every node
/// with the values of its children (a `Let`'s one child is its expression), in the order a
/// recursive left-to-right walk of the inlined tree would first meet them; a `Let` met
/// again takes its value from `memo` (so a walk costs one visit per distinct node, and
/// depth costs heap, not stack).
pub fn fold_dag<T: Clone, E>(
    e: &Expr,
    memo: &mut SharedMemo<T>,
    f: &mut NodeFn<'_, T, E>,
) -> Result<T, E> {
    let mut work = vec![Step::Enter(e)];
    let mut vals: Vec<T> = Vec::new();
    while let Some(step) = work.pop() {
        match step {
            Step::Enter(x) => match x {
                Expr::Let(s) => match memo.get(s) {
                    Some(v) => vals.push(v.clone()),
                    None => {
                        work.push(Step::Exit(x));
                        work.push(Step::Enter(&s.expr));
                    }
                },
                Expr::Neg(a) => {
                    work.push(Step::Exit(x));
                    work.push(Step::Enter(a));
                }
                Expr::Binary(_, a, b) => {
                    work.push(Step::Exit(x));
                    work.push(Step::Enter(b));
                    work.push(Step::Enter(a));
                }
                Expr::Call(_, args) => {
                    work.push(Step::Exit(x));
                    work.extend(args.iter().rev().map(Step::Enter));
                }
                leaf => vals.push(f(leaf, &[])?),
            },
            Step::Exit(x) => {
                let n = match x {
                    Expr::Let(_) | Expr::Neg(_) => 1,
                    Expr::Binary(..) => 2,
                    Expr::Call(_, args) => args.len(),
                    _ => 0,
                };
                let at = vals.len() - n;
                let v = f(x, &vals[at..])?;
                vals.truncate(at);
                if let Expr::Let(s) = x {
                    memo.insert(s, v.clone());
                }
                vals.push(v);
            }
        }
    }
    Ok(vals.pop().expect("a walk leaves one value"))
}

/// Evaluates an IR expression with `leaf` giving the value of inputs, params, free
/// parameters, measured values and observables.
pub fn eval_expr(e: &Expr, leaf: &mut dyn FnMut(&Expr) -> f64) -> f64 {
    let r: Result<f64, Infallible> = fold_dag(e, &mut SharedMemo::default(), &mut |x, v| {
        Ok(match x {
            Expr::Const(c) => *c,
            Expr::Neg(_) => -v[0],
            Expr::Binary(op, ..) => {
                let (x, y) = (v[0], v[1]);
                match op {
                    BinaryOp::Add => x + y,
                    BinaryOp::Sub => x - y,
                    BinaryOp::Mul => x * y,
                    BinaryOp::Div => x / y,
                    BinaryOp::Pow => pow_real(x, y),
                }
            }
            Expr::Call(f, _) => f.apply_real(v),
            Expr::Let(_) => v[0],
            other => leaf(other),
        })
    });
    match r {
        Ok(v) => v,
        Err(never) => match never {},
    }
}

/// Visits every leaf (non-arithmetic node) of an expression; a shared `let` reached twice
/// is visited once.
pub fn visit_leaves(e: &Expr, f: &mut dyn FnMut(&Expr)) {
    visit_leaves_in(e, &mut SharedMemo::default(), f)
}

/// [`visit_leaves`] with a memo kept across expressions: a `let` several expressions share
/// is visited once in all (so a walk over a whole program stays linear).
pub fn visit_leaves_in(e: &Expr, memo: &mut SharedMemo<()>, f: &mut dyn FnMut(&Expr)) {
    let r: Result<(), Infallible> = fold_dag(e, memo, &mut |x, _| {
        if !matches!(
            x,
            Expr::Const(_) | Expr::Neg(_) | Expr::Binary(..) | Expr::Call(..) | Expr::Let(_)
        ) {
            f(x);
        }
        Ok(())
    });
    if let Err(never) = r {
        match never {}
    }
}

/// Adds `e`'s node count to `n`, stopping once past `limit` (so the walk's cost and depth are
/// bounded by `limit`). `inline_lets`: a shared let counts its whole expression (its inlined
/// size), else one node.
pub fn count_nodes(e: &Expr, n: &mut usize, limit: usize, inline_lets: bool) {
    if *n > limit {
        return;
    }
    *n += 1;
    match e {
        Expr::Neg(a) => count_nodes(a, n, limit, inline_lets),
        Expr::Binary(_, a, b) => {
            count_nodes(a, n, limit, inline_lets);
            count_nodes(b, n, limit, inline_lets);
        }
        Expr::Call(_, args) => args
            .iter()
            .for_each(|a| count_nodes(a, n, limit, inline_lets)),
        Expr::Let(s) if inline_lets => count_nodes(&s.expr, n, limit, inline_lets),
        _ => {}
    }
}

/// Whether `e` with every let inlined has at most `limit` nodes.
pub fn inlined_size_at_most(e: &Expr, limit: usize) -> bool {
    let mut n = 0;
    count_nodes(e, &mut n, limit, true);
    n <= limit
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
        // `-a` of `let a = -x` is `x`, as when lets were inlined
        Expr::Let(s) => match &s.expr {
            Expr::Neg(inner) => (**inner).clone(),
            _ => Expr::Neg(Box::new(Expr::Let(s))),
        },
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
