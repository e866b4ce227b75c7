//! Intermediate representation: the flat `Program` (program.rs), lowering from the AST
//! (lower/), expression utilities (expr.rs), the lints on the lowered program (lints.rs), the
//! noise model's pass (noise.rs), its printed forms (print.rs), the parameter vector
//! (params.rs), the scalar expression tape (tape.rs), the trailing channels that need no density
//! matrix (trailing.rs), what Strawberry Fields computes
//! differently (portability.rs) and the Blackbird writer (export.rs).

pub mod export;
pub mod expr;
pub mod lints;
pub mod lower;
pub mod noise;
pub mod params;
pub mod portability;
pub mod print;
pub mod program;
pub mod tape;
pub mod trailing;

pub use program::*;
