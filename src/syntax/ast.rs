//! The syntax tree of one source file, with our own spans; produced by `parser.rs`, read by
//! `sema` and `ir::lower`.

use crate::source::Span;

/// A name with where it was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TypeName {
    Int,
    Float,
    Complex,
    Str,
    Bool,
}

impl TypeName {
    pub fn from_name(s: &str) -> Option<TypeName> {
        Some(match s {
            "int" => TypeName::Int,
            "float" => TypeName::Float,
            "complex" => TypeName::Complex,
            "str" => TypeName::Str,
            "bool" => TypeName::Bool,
            _ => return None,
        })
    }

    pub fn as_str(self) -> &'static str {
        match self {
            TypeName::Int => "int",
            TypeName::Float => "float",
            TypeName::Complex => "complex",
            TypeName::Str => "str",
            TypeName::Bool => "bool",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Int(i64),
    Float(f64),
    /// A complex literal `re+imj`; `pair` when written with a real part (Blackbird's COMPLEX
    /// token carries its sign: `-re+imj` negates only `re`).
    Complex {
        re: f64,
        im: f64,
        pair: bool,
    },
    Str(String),
    Bool(bool),
    Name(String),
    /// `{name}`.
    Free(String),
    Neg(Box<Expr>),
    Pos(Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `f(args)`; also observables `X(0)`, `mean(...)`.
    Call(Ident, Vec<Expr>),
    /// `A[k]` or `A[i, j]`.
    Index(Box<Expr>, Vec<Expr>),
    /// `[a, b, c]`.
    List(Vec<Expr>),
    /// Placeholder where the parser recovered from an error.
    Error,
}

/// One gate argument: positional or `kw=value`.
#[derive(Clone, Debug, PartialEq)]
pub enum OpArg {
    Positional(Expr),
    Keyword(Ident, Expr),
}

/// The value side of a typed declaration.
#[derive(Clone, Debug, PartialEq)]
pub enum DeclValue {
    Expr(Expr),
    /// Indented rows of an array, each a list of expressions.
    Rows(Vec<(Vec<Expr>, Span)>),
}

#[derive(Clone, Debug, PartialEq)]
pub enum LoopIter {
    /// `start:stop` or `start:stop:step` (stop exclusive, as Python's `range`).
    Range(Box<(Expr, Expr, Option<Expr>)>),
    List(Vec<Expr>),
}

/// A trainable parameter's initialiser after `~`.
#[derive(Clone, Debug, PartialEq)]
pub struct Init {
    pub name: Ident,
    pub args: Vec<Expr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    pub kind: StmtKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    Name(Ident),
    Version(String, Span),
    /// `target NAME (k=v, ...)`.
    Target(Ident, Vec<(Ident, Expr)>),
    /// `type NAME (k=v, ...)`.
    Type(Ident, Vec<(Ident, Expr)>),
    Include(String, Span),
    Decl {
        ty: TypeName,
        array: bool,
        name: Ident,
        shape: Option<Vec<Expr>>,
        value: DeclValue,
    },
    /// `Name(args) | modes`; `args` is `None` for the alias form without parentheses.
    Op {
        name: Ident,
        args: Option<Vec<OpArg>>,
        modes: Vec<Expr>,
    },
    For {
        ty: Option<TypeName>,
        var: Ident,
        iter: LoopIter,
        body: Vec<Stmt>,
    },
    Input {
        name: Ident,
        shape: Vec<Expr>,
    },
    Param {
        name: Ident,
        shape: Vec<Expr>,
        init: Init,
    },
    Let {
        name: Ident,
        value: Expr,
    },
    Output {
        name: Ident,
        value: Expr,
    },
    Def {
        name: Ident,
        params: Vec<Ident>,
        modes: Vec<Ident>,
        body: Vec<Stmt>,
    },
}

/// A parsed file: its statements in order (header lines included).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct File {
    pub stmts: Vec<Stmt>,
}
