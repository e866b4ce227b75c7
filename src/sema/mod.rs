//! Semantic analysis: the gate table (gates.rs), the expression language's functions
//! (functions.rs), "did you mean" (suggest.rs), the lints on the syntax tree (lints.rs) and
//! the Blackbird 0.5 syntax lints of `.xbb` files (portability.rs).
//! The value-dependent checks (names, types, shapes, indices, arity against the table) run
//! during lowering in `ir/lower/`, where every unrolled iteration is seen; the lints on the
//! lowered program are in `ir/lints.rs`.

pub mod functions;
pub mod gate_docs;
pub mod gates;
pub mod lints;
pub mod portability;
pub mod suggest;
