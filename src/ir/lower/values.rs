//! The values of compile-time evaluation (`Val`) and what names are bound to (`Bind`).

use crate::ir::program::*;
use crate::source::Span;
use crate::syntax::ast::{self, Stmt, TypeName};
use num_complex::Complex64;
use std::rc::Rc;

/// A compile-time value during lowering.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Val {
    Int(i64),
    Float(f64),
    Complex(Complex64),
    Bool(bool),
    Str(String),
    /// A real scalar depending on inputs, params, free parameters, `qN` or observables.
    Sym(Expr),
    Arr(Arr),
}

/// A compile-time array: row-major elements, and the element type when one was declared.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Arr {
    pub(super) dtype: Option<ScalarType>,
    pub(super) shape: Vec<usize>,
    pub(super) data: Vec<Val>,
}

impl Val {
    /// The type as diagnostics name it.
    pub(super) fn type_name(&self) -> &'static str {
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

    /// The value as a real number, when it is an integer or a float.
    pub(super) fn real_const(&self) -> Option<f64> {
        match self {
            Val::Int(i) => Some(*i as f64),
            Val::Float(f) => Some(*f),
            _ => None,
        }
    }
}

/// What a name in scope stands for.
#[derive(Clone)]
pub(super) enum Bind {
    Val {
        val: Val,
        decl: Span,
    },
    Def(Rc<DefInfo>),
    /// A name whose declaration had an error: uses stay silent (no cascade of E0201).
    Poison,
}

/// A `def`: its parameters, mode names and body, expanded at each use.
pub(super) struct DefInfo {
    pub(super) name: String,
    pub(super) params: Vec<ast::Ident>,
    pub(super) modes: Vec<ast::Ident>,
    pub(super) body: Vec<Stmt>,
    pub(super) span: Span,
}

/// The value a declaration binds: a symbolic expression (or array element) becomes one
/// shared node named after the declaration, so every use refers to it instead of copying it.
pub(super) fn share(name: &str, val: Val) -> Val {
    fn node(name: String, e: Expr) -> Expr {
        match e {
            Expr::Neg(_) | Expr::Binary(..) | Expr::Call(..) => Expr::Let(SharedExpr::new(name, e)),
            leaf => leaf,
        }
    }
    match val {
        Val::Sym(e) => Val::Sym(node(name.to_string(), e)),
        Val::Arr(mut a) => {
            for (i, x) in a.data.iter_mut().enumerate() {
                if let Val::Sym(e) = x {
                    let e = std::mem::replace(e, Expr::Const(0.0));
                    *x = Val::Sym(node(format!("{name}[{i}]"), e));
                }
            }
            Val::Arr(a)
        }
        other => other,
    }
}

/// Node count of a value's own expressions (a shared let counts one), stopping early once
/// past `limit`.
pub(super) fn val_nodes(v: &Val, limit: usize) -> usize {
    let count =
        |e: &Expr, n: &mut usize, limit: usize| crate::ir::expr::count_nodes(e, n, limit, false);
    let mut n = 0;
    match v {
        Val::Sym(e) => count(e, &mut n, limit),
        Val::Arr(a) => {
            for x in &a.data {
                if let Val::Sym(e) = x {
                    count(e, &mut n, limit);
                }
                if n > limit {
                    break;
                }
            }
        }
        _ => {}
    }
    n
}

/// A number as a complex (NaN for anything else).
pub(super) fn as_complex(v: &Val) -> Complex64 {
    match v {
        Val::Int(i) => Complex64::new(*i as f64, 0.0),
        Val::Float(f) => Complex64::new(*f, 0.0),
        Val::Complex(c) => *c,
        _ => Complex64::new(f64::NAN, 0.0),
    }
}

/// The IR element type of a declared type.
pub(super) fn scalar_type(t: TypeName) -> ScalarType {
    match t {
        TypeName::Int => ScalarType::Int,
        TypeName::Float => ScalarType::Float,
        TypeName::Complex => ScalarType::Complex,
        TypeName::Str => ScalarType::Str,
        TypeName::Bool => ScalarType::Bool,
    }
}
