//! Syntax: tokens (logos), the parser (chumsky) and the AST.

pub mod ast;
pub mod format;
pub mod parser;
pub mod token;

pub use parser::{parse, parse_expr_text, Dialect};
