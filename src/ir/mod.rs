//! Intermediate representation: the flat `Program` (program.rs), lowering from the AST
//! (lower/), expression utilities (expr.rs), the lints on the lowered program (lints.rs),
//! its printed forms (print.rs) and the scalar expression tape (tape.rs).

pub mod expr;
pub mod lints;
pub mod lower;
pub mod params;
pub mod print;
pub mod program;
pub mod tape;

pub use program::*;
