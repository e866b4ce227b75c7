//! Observables in outputs: `mean(X(m))`, `var(P(m))`, `mean(Quad(m, phi))`, `mean(N(m))` and
//! `norm()`, read by [`ObservableReader`], which borrows the walker.

use super::values::Val;
use super::Lowerer;
use crate::diag::Diagnostic;
use crate::ir::program::*;
use crate::source::Span;
use crate::syntax::ast::{self, ExprKind};

/// Reads one observable expression; borrows the walker.
pub(super) struct ObservableReader<'w, 'a> {
    pub(super) walker: &'w mut Lowerer<'a>,
}

impl ObservableReader<'_, '_> {
    /// `f(args)` where `f` is `mean`, `var`, `norm` or a bare `X`/`P`/`Quad`/`N` (E0214).
    pub(super) fn read(&mut self, f: &ast::Ident, args: &[ast::Expr], span: Span) -> Option<Val> {
        if !self.walker.in_output {
            self.walker.push(
                Diagnostic::error(
                    "E0214",
                    format!(
                        "`{}(...)` is an observable: only outputs may use it",
                        f.name
                    ),
                )
                .with_primary(span, "outside an `output`")
                .with_help("write it in an `output NAME = ...` line"),
            );
            return None;
        }
        match f.name.as_str() {
            "norm" => {
                if !args.is_empty() {
                    self.walker.err(
                        "E0214",
                        span,
                        "`norm()` takes no arguments",
                        "arguments given",
                    );
                    return None;
                }
                Some(Val::Sym(Expr::Observable(Observable {
                    stat: Stat::Mean,
                    kind: ObservableKind::Norm,
                })))
            }
            "mean" | "var" => {
                let stat = if f.name == "mean" {
                    Stat::Mean
                } else {
                    Stat::Var
                };
                let inner = match args {
                    [a] => a,
                    _ => {
                        self.walker.err(
                            "E0214",
                            span,
                            format!("`{}` takes one observable", f.name),
                            "expected one argument",
                        );
                        return None;
                    }
                };
                let ExprKind::Call(g, gargs) = &inner.kind else {
                    self.walker.push(
                        Diagnostic::error("E0214", format!("`{}` needs an observable: `X(m)`, `P(m)`, `Quad(m, phi)` or `N(m)`", f.name))
                            .with_primary(inner.span, "not an observable"),
                    );
                    return None;
                };
                let want = if g.name == "Quad" { 2 } else { 1 };
                if !matches!(g.name.as_str(), "X" | "P" | "Quad" | "N") || gargs.len() != want {
                    self.walker.push(
                        Diagnostic::error("E0214", format!("`{}` needs an observable: `X(m)`, `P(m)`, `Quad(m, phi)` or `N(m)`", f.name))
                            .with_primary(inner.span, "not an observable"),
                    );
                    return None;
                }
                let m = match self.walker.eval(&gargs[0])? {
                    Val::Int(m) if (0..1_000_000).contains(&m) => m as usize,
                    v => {
                        self.walker.err(
                            "E0227",
                            gargs[0].span,
                            format!(
                                "a mode must be a non-negative integer, found `{}`",
                                v.type_name()
                            ),
                            "not a mode",
                        );
                        return None;
                    }
                };
                let kind = match g.name.as_str() {
                    "X" => ObservableKind::X(m),
                    "P" => ObservableKind::P(m),
                    "N" => ObservableKind::N(m),
                    _ => {
                        let v = self.walker.eval(&gargs[1])?;
                        match v.real_const() {
                            Some(phi) => ObservableKind::Quad(m, phi),
                            None => {
                                self.walker.err(
                                    "E0213",
                                    gargs[1].span,
                                    "the angle of `Quad` must be a real constant",
                                    "not a constant",
                                );
                                return None;
                            }
                        }
                    }
                };
                Some(Val::Sym(Expr::Observable(Observable { stat, kind })))
            }
            other => {
                self.walker.push(
                    Diagnostic::error(
                        "E0214",
                        format!("`{other}(...)` must be inside `mean(...)` or `var(...)`"),
                    )
                    .with_primary(span, "bare observable")
                    .with_help(format!("write `mean({})`", self.walker.source_text(span))),
                );
                None
            }
        }
    }
}
