//! Formatting for `cvc run` / `cvc grad`: JSON and human-readable tables.
