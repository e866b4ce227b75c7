//! cvc: a compiler, truncated-Fock simulator and PPO trainer for photonic
//! (continuous-variable) quantum circuits written as `.cv` / Blackbird `.xbb` files.
//!
//! Data flows one way: `syntax` (tokens, parser, AST) -> `sema` (names, types, gate table,
//! lints) -> `ir` (flat program, scalar tape) -> `sim` (Fock states, gates, observables,
//! adjoint gradients) -> `rl` (environments, policies, PPO) -> `report` (plots, drawings) -> `sweep` (grids of
//! training runs on this machine's cores or a Ray cluster).

pub mod diag;
pub mod driver;
pub mod exec;
pub mod ir;
pub mod lsp;
pub mod report;
pub mod rl;
pub mod sema;
pub mod sim;
pub mod source;
pub mod sweep;
pub mod syntax;

pub use driver::{check, check_source, compile, dialect_of, Checked, Options};
pub use syntax::Dialect;
