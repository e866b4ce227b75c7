//! Semantic analysis: the gate table (gates.rs) and the whole-program checks and lints
//! (lints.rs). The value-dependent checks (names, types, shapes, indices, arity against the
//! table) run during lowering in `ir/lower.rs`, where every unrolled iteration is seen.

pub mod gate_docs;
pub mod gates;
pub mod lints;
