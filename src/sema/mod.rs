//! Semantic analysis: names, scopes, types, shapes, the gate table and lints.

pub mod gates;
