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
            // the unused declarations by start, to find those inside a param's line fast
            let mut unused_spans: Vec<Span> = unused.iter().map(|(_, s, _)| *s).collect();
            unused_spans.sort_by_key(|s| (s.start, s.end));
            let declared_unused = |p: Span| {
                let from = unused_spans.partition_point(|s| s.start < p.start);
                unused_spans[from..]
                    .iter()
                    .take_while(|s| s.start <= p.end)
                    .any(|s| s.end <= p.end)
            };
            for (pi, p) in prog.params.iter().enumerate() {
                if declared_unused(p.span) {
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

/// Bytes of the gate workspaces the executor allocates for any circuit at cutoff `c`, whatever
/// its modes: the two-mode sector tables' data (`sum_n size_n^2 = (c-1)c(2c-1)/3 + c^2`
/// entries, block sizes 1..c..1 over the photon-number sectors) held twice (the weights buffer,
/// with a dense `c^2` block more, and the sector scratch), of 16-byte amplitudes. They grow as
/// the cube of the cutoff: 10 GB each at cutoff 1000.
pub fn gate_workspace_bytes(c: usize) -> u128 {
    let c = c.max(1) as u128;
    let sector = (c - 1) * c * (2 * c - 1) / 3 + c * c;
    (2 * sector + c * c) * 16
}

fn human_bytes(b: f64) -> String {
    if b >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", b / (1u64 << 30) as f64)
    } else {
        format!("{:.1} MiB", b / (1u64 << 20) as f64)
    }
}

/// The flags that set the memory limit, for the help of E0270.
const LIMIT_FLAGS: &str = "`--max-state-bytes` (check, lower) or `--max-bytes` (run, grad)";

/// Refuses a state that would not fit (cutoff^modes complex amplitudes of 16 bytes each for a
/// pure state, cutoff^(2 modes) for the density matrix a channel or mixed preparation needs,
/// see [`crate::ir::trailing`]), and gate workspaces that would not (they grow as cutoff^3,
/// see [`gate_workspace_bytes`]).
pub fn memory_guard(prog: &Program, limit: u64, span: Span) -> Option<Diagnostic> {
    let cutoff = prog.cutoff? as f64;
    let trailing = crate::ir::trailing::trailing_channels(prog);
    let mixed_by = crate::ir::trailing::density_matrix_op(prog, &trailing.peeled);
    let axes = if mixed_by.is_some() {
        prog.modes.saturating_mul(2)
    } else {
        prog.modes
    };
    let bytes = cutoff.powi(axes.min(i32::MAX as usize) as i32) * 16.0;
    if bytes > limit as f64 {
        let what = if mixed_by.is_some() {
            "density matrix"
        } else {
            "state"
        };
        let d = Diagnostic::error(
            "E0270",
            format!(
                "the {what} would need {} ({} modes at cutoff {}), over the limit of {}",
                human_bytes(bytes),
                prog.modes,
                prog.cutoff.unwrap_or(0),
                human_bytes(limit as f64)
            ),
        )
        .with_primary(span, "cutoff set here")
        .with_help(format!(
            "lower `cutoff_dim`, use fewer modes, or raise the limit with {LIMIT_FLAGS}"
        ));
        Some(match mixed_by {
            Some(op) => d
                .with_secondary(op.span, "makes the state a density matrix")
                .with_note(
                    "a density matrix holds cutoff^(2 x modes) complex amplitudes of 16 bytes; a \
                     loss channel with constant arguments after which nothing else acts on its \
                     mode needs none",
                ),
            None => d.with_note("a pure state holds cutoff^modes complex amplitudes of 16 bytes"),
        })
    } else {
        let work = gate_workspace_bytes(prog.cutoff.unwrap_or(1));
        (work > u128::from(limit)).then(|| {
            Diagnostic::error(
                "E0270",
                format!(
                    "the gate workspaces would need {} at cutoff {}, over the limit of {}",
                    human_bytes(work as f64),
                    prog.cutoff.unwrap_or(0),
                    human_bytes(limit as f64)
                ),
            )
            .with_primary(span, "cutoff set here")
            .with_help(format!(
                "lower `cutoff_dim`, or raise the limit with {LIMIT_FLAGS}"
            ))
            .with_note(
                "the two-mode gate tables hold about 2/3 cutoff^3 complex amplitudes of 16 \
                 bytes, twice, whatever the number of modes",
            )
        })
    }
}
