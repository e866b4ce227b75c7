//! The functions callable in expressions: each name, its arity, and whether it is a `.cv`
//! addition (Blackbird 0.5 has the first 15 only).

/// One callable function of the expression language.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FunctionSpec {
    pub name: &'static str,
    /// Number of arguments.
    pub arity: usize,
    /// Not in Blackbird 0.5: a `.cv` file using it is not valid Blackbird (lint W0008).
    pub cv_only: bool,
}

const fn f(name: &'static str, arity: usize, cv_only: bool) -> FunctionSpec {
    FunctionSpec {
        name,
        arity,
        cv_only,
    }
}

/// Every function, in the order "did you mean" prefers on a tie.
pub const FUNCTIONS: &[FunctionSpec] = &[
    f("sqrt", 1, false),
    f("exp", 1, false),
    f("log", 1, false),
    f("sin", 1, false),
    f("cos", 1, false),
    f("tan", 1, false),
    f("arcsin", 1, false),
    f("arccos", 1, false),
    f("arctan", 1, false),
    f("sinh", 1, false),
    f("cosh", 1, false),
    f("tanh", 1, false),
    f("arcsinh", 1, false),
    f("arccosh", 1, false),
    f("arctanh", 1, false),
    f("atan", 1, true),
    f("atan2", 2, true),
    f("abs", 1, true),
    f("sign", 1, true),
    f("pow", 2, true),
    f("min", 2, true),
    f("max", 2, true),
    f("clip", 3, true),
];

/// The function of that name (case-sensitive).
pub fn lookup(name: &str) -> Option<&'static FunctionSpec> {
    FUNCTIONS.iter().find(|f| f.name == name)
}

/// Every function name, in table order.
pub fn names() -> impl Iterator<Item = &'static str> {
    FUNCTIONS.iter().map(|f| f.name)
}

/// True for the `.cv`-only functions.
pub fn is_cv_only(name: &str) -> bool {
    lookup(name).is_some_and(|f| f.cv_only)
}
