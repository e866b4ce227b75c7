//! Intermediate representation: the flat `Program` (program.rs), lowering from the AST
//! (lower.rs) and the scalar expression tape (tape.rs).

pub mod lower;
pub mod params;
pub mod program;
pub mod tape;

pub use program::*;
