//! Lints on the lowered program (language.md §5): unused declarations, params that reach no
//! output (a backward light cone over the ops), feed-forward and TDM notes, and the memory
//! guard for modes x cutoff. They read the IR, so they live here, not in `sema`.

use crate::diag::Diagnostic;
use crate::ir::expr::visit_leaves;
use crate::ir::program::{Arg, Expr, ObservableKind, Program};
use crate::source::Span;
use std::collections::HashSet;

/// Lints on the lowered program.
pub fn program_lints(
    prog: &Program,
    unused: &[(String, Span, &'static str)],
    root_span: Span,
) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    for (name, span, what) in unused {
        out.push(
            Diagnostic::warning("W0002", format!("{what} `{name}` is never used"))
                .with_primary(*span, "declared here")
                .with_help(format!(
                    "remove it, or prefix the use you meant; `{name}` is not read anywhere"
                )),
        );
    }
    // params whose value reaches no output: walk the ops backwards from the observed modes
    if !prog.params.is_empty() {
        if prog.outputs.is_empty() {
            out.push(
                Diagnostic::warning("W0004", "this circuit has trainable params but no `output`")
                    .with_primary(prog.params[0].span, "trainable parameter")
                    .with_help("add `output NAME = mean(X(0))` (or another observable) so training has something to read"),
            );
        } else {
            let mut reached: HashSet<(usize, usize)> = HashSet::new();
            let mut live: HashSet<usize> = HashSet::new();
            for o in &prog.outputs {
                for e in &o.elements {
                    visit_leaves(e, &mut |x| match x {
                        Expr::Param { param, index } => {
                            reached.insert((*param, *index));
                        }
                        Expr::Observable(ob) => match ob.kind {
                            ObservableKind::X(m)
                            | ObservableKind::P(m)
                            | ObservableKind::N(m)
                            | ObservableKind::Quad(m, _) => {
                                live.insert(m);
                            }
                            ObservableKind::Norm => live.extend(0..prog.modes),
                        },
                        _ => {}
                    });
                }
            }
            for op in prog.ops.iter().rev() {
                if op.modes.iter().any(|m| live.contains(m)) {
                    live.extend(op.modes.iter().copied());
                    for a in op.args.iter().chain(op.kwargs.iter().map(|(_, a)| a)) {
                        if let Arg::Expr(e) = a {
                            visit_leaves(e, &mut |x| {
                                if let Expr::Param { param, index } = x {
                                    reached.insert((*param, *index));
                                }
                            });
                        }
                    }
                }
            }
            for (pi, p) in prog.params.iter().enumerate() {
                if unused
                    .iter()
                    .any(|(_, s, _)| *s == p.span || s.start >= p.span.start && s.end <= p.span.end)
                {
                    continue;
                }
                let n: usize = p.shape.iter().product();
                let missing: Vec<usize> = (0..n).filter(|i| !reached.contains(&(pi, *i))).collect();
                if !missing.is_empty() {
                    let which = if p.shape.is_empty() {
                        String::new()
                    } else if missing.len() == n {
                        " (all elements)".to_string()
                    } else {
                        format!(
                            " ({} of {n} elements, first flat index {})",
                            missing.len(),
                            missing[0]
                        )
                    };
                    out.push(
                        Diagnostic::warning("W0003", format!("param `{}`{which} reaches no output", p.name))
                            .with_primary(p.span, "trainable but has no effect on any output")
                            .with_note("its gates act only on modes no output observes, or it feeds only unused values"),
                    );
                }
            }
        }
    }
    let mut feed = None;
    for op in &prog.ops {
        for a in op.args.iter().chain(op.kwargs.iter().map(|(_, a)| a)) {
            if let Arg::Expr(e) = a {
                visit_leaves(e, &mut |x| {
                    if matches!(x, Expr::Measured(_)) && feed.is_none() {
                        feed = Some(op.span);
                    }
                });
            }
        }
    }
    if let Some(sp) = feed {
        out.push(
            Diagnostic::warning(
                "W0021",
                "feed-forward (`qN` measured values) is not supported by the simulator yet",
            )
            .with_primary(sp, "uses a measured value")
            .with_note("`cvc check` accepts the program; running it will refuse"),
        );
    }
    if let Some(t) = &prog.program_type {
        if t.name == "tdm" {
            out.push(
                Diagnostic::warning(
                    "W0020",
                    "time-domain (`type tdm`) programs are not supported by the simulator yet",
                )
                .with_primary(root_span, "a TDM program")
                .with_note("`cvc check` accepts the program; running it will refuse"),
            );
        }
    }
    out
}

/// Refuses a state that would not fit: cutoff^modes complex amplitudes of 16 bytes each.
pub fn memory_guard(prog: &Program, limit: u64, span: Span) -> Option<Diagnostic> {
    let cutoff = prog.cutoff? as f64;
    let bytes = cutoff.powi(prog.modes.min(i32::MAX as usize) as i32) * 16.0;
    if bytes > limit as f64 {
        let human = |b: f64| {
            if b >= (1u64 << 30) as f64 {
                format!("{:.1} GiB", b / (1u64 << 30) as f64)
            } else {
                format!("{:.1} MiB", b / (1u64 << 20) as f64)
            }
        };
        Some(
            Diagnostic::error(
                "E0270",
                format!(
                    "the state would need {} ({} modes at cutoff {}), over the limit of {}",
                    human(bytes),
                    prog.modes,
                    prog.cutoff.unwrap_or(0),
                    human(limit as f64)
                ),
            )
            .with_primary(span, "cutoff set here")
            .with_help(
                "lower `cutoff_dim`, use fewer modes, or raise the limit with `--max-state-bytes`",
            )
            .with_note("a pure state holds cutoff^modes complex amplitudes of 16 bytes"),
        )
    } else {
        None
    }
}
