//! The values of compile-time evaluation (`Val`), what names are bound to (`Bind`), and their
//! conversion to the IR's values and expressions.

use super::{Lowerer, MAX_EXPR_NODES};
use crate::ir::print::{expr_to_string, format_f64};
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

impl Lowerer<'_> {
    /// A value as the drawer's group labels write it (`for k = 2`).
    pub(super) fn val_text(&self, v: &Val) -> String {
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
            Val::Sym(e) => expr_to_string(e, &self.program),
            Val::Arr(a) => format!("array{:?}", a.shape),
        }
    }

    /// A compile-time value as an IR `Value`; E0213 for a symbolic one.
    pub(super) fn value_of(&mut self, v: Val, span: Span) -> Option<Value> {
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

    /// A real scalar as an IR expression; E0204 for anything else.
    pub(super) fn expr_of(&mut self, v: &Val, span: Span) -> Option<Expr> {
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
}

/// Node count of a value's expressions, stopping early past the limit.
pub(super) fn val_nodes(v: &Val) -> usize {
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
