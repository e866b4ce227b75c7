//! Checks and lints of language.md §5 that look at the whole tree or the lowered program:
//! the precedence trap, Blackbird portability of `.cv` files, unused declarations, params
//! that reach no output (a backward light cone over the ops), feed-forward/TDM notes, the
//! header, and the memory guard for modes x cutoff.

use crate::diag::Diagnostic;
use crate::ir::lower::{visit_leaves, CV_ONLY_FUNCTIONS};
use crate::ir::program::{Arg, Expr, ObservableKind, Program};
use crate::source::{SourceFile, Span};
use crate::syntax::ast::{
    BinOp, DeclValue, Expr as AExpr, ExprKind, File, LoopIter, OpArg, Stmt, StmtKind,
};
use crate::syntax::Dialect;
use std::collections::HashSet;

/// Default memory limit for one state vector: 4 GiB.
pub const DEFAULT_MAX_STATE_BYTES: u64 = 4 << 30;

fn exprs_of(s: &Stmt, out: &mut Vec<AExpr>) {
    match &s.kind {
        StmtKind::Target(_, o) | StmtKind::Type(_, o) => {
            out.extend(o.iter().map(|(_, e)| e.clone()))
        }
        StmtKind::Decl { shape, value, .. } => {
            if let Some(sh) = shape {
                out.extend(sh.iter().cloned());
            }
            match value {
                DeclValue::Expr(e) => out.push(e.clone()),
                DeclValue::Rows(rows) => {
                    rows.iter().for_each(|(r, _)| out.extend(r.iter().cloned()))
                }
            }
        }
        StmtKind::Op { args, modes, .. } => {
            for a in args.iter().flatten() {
                match a {
                    OpArg::Positional(e) | OpArg::Keyword(_, e) => out.push(e.clone()),
                }
            }
            out.extend(modes.iter().cloned());
        }
        StmtKind::For { iter, body, .. } => {
            match iter {
                LoopIter::Range(r) => {
                    let (a, b, c) = &**r;
                    out.push(a.clone());
                    out.push(b.clone());
                    if let Some(c) = c {
                        out.push(c.clone());
                    }
                }
                LoopIter::List(v) => out.extend(v.iter().cloned()),
            }
            body.iter().for_each(|s| exprs_of(s, out));
        }
        StmtKind::Input { shape, .. } => out.extend(shape.iter().cloned()),
        StmtKind::Param { shape, init, .. } => {
            out.extend(shape.iter().cloned());
            out.extend(init.args.iter().cloned());
        }
        StmtKind::Let { value, .. } | StmtKind::Output { value, .. } => out.push(value.clone()),
        StmtKind::Def { body, .. } => body.iter().for_each(|s| exprs_of(s, out)),
        _ => {}
    }
}

fn walk<'e>(e: &'e AExpr, f: &mut dyn FnMut(&'e AExpr)) {
    f(e);
    match &e.kind {
        ExprKind::Neg(a) | ExprKind::Pos(a) => walk(a, f),
        ExprKind::Binary(_, a, b) => {
            walk(a, f);
            walk(b, f);
        }
        ExprKind::Call(_, args) | ExprKind::List(args) => args.iter().for_each(|a| walk(a, f)),
        ExprKind::Index(b, ix) => {
            walk(b, f);
            ix.iter().for_each(|a| walk(a, f));
        }
        _ => {}
    }
}

/// Lints on the syntax tree of one file.
pub fn ast_lints(file: &File, src: &SourceFile, dialect: Dialect) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let mut exprs = Vec::new();
    file.stmts.iter().for_each(|s| exprs_of(s, &mut exprs));
    let text = src.text.as_str();
    let first_nonblank_after = |pos: usize| -> usize {
        let rest = text.get(pos..).unwrap_or("");
        pos + rest.len() - rest.trim_start().len()
    };
    // precedence trap: `-x**2` reads (-x)**2 in .xbb and -(x**2) in .cv
    for e in &exprs {
        walk(e, &mut |x| {
            let trap = match (&x.kind, dialect) {
                (ExprKind::Neg(inner), Dialect::Cv) => match &inner.kind {
                    ExprKind::Binary(BinOp::Pow, ..) => {
                        text.as_bytes().get(x.span.start as usize) == Some(&b'-')
                            && first_nonblank_after(x.span.start as usize + 1)
                                == inner.span.start as usize
                    }
                    _ => false,
                },
                (ExprKind::Binary(BinOp::Pow, base, _), Dialect::Xbb) => {
                    matches!(base.kind, ExprKind::Neg(_))
                        && text.as_bytes().get(x.span.start as usize) == Some(&b'-')
                }
                _ => false,
            };
            if trap {
                let (this, other) = match dialect {
                    Dialect::Xbb => (
                        "`(-x)**y` here (Blackbird's reading)",
                        "`-(x**y)` in a `.cv` file",
                    ),
                    Dialect::Cv => (
                        "`-(x**y)` here (Python's reading)",
                        "`(-x)**y` in a `.xbb` file",
                    ),
                };
                out.push(
                    Diagnostic::warning(
                        "W0006",
                        "unary minus before `**` reads differently in `.xbb` and `.cv`",
                    )
                    .with_primary(x.span, format!("this is {this}"))
                    .with_note(format!("the same text means {other}"))
                    .with_help("add parentheses to say which you mean"),
                );
            }
        });
    }
    if dialect == Dialect::Cv {
        out.extend(portability(file, &exprs, text));
    }
    out
}

fn has_cv_statements(stmts: &[Stmt]) -> bool {
    stmts.iter().any(|s| match &s.kind {
        StmtKind::Input { .. }
        | StmtKind::Param { .. }
        | StmtKind::Let { .. }
        | StmtKind::Output { .. }
        | StmtKind::Def { .. } => true,
        StmtKind::For { body, .. } => has_cv_statements(body),
        _ => false,
    })
}

fn nested_loop(stmts: &[Stmt], depth: usize) -> Option<Span> {
    for s in stmts {
        if let StmtKind::For { body, .. } = &s.kind {
            if depth >= 1 {
                return Some(s.span);
            }
            if let Some(sp) = nested_loop(body, depth + 1) {
                return Some(sp);
            }
        }
    }
    None
}

/// A `.cv` file written with Blackbird statements only, that Blackbird would still reject or
/// read differently: says where, once.
fn portability(file: &File, exprs: &[AExpr], text: &str) -> Vec<Diagnostic> {
    if has_cv_statements(&file.stmts) {
        return Vec::new();
    }
    let mut spots: Vec<(Span, String)> = Vec::new();
    for e in exprs {
        walk(e, &mut |x| match &x.kind {
            ExprKind::Call(f, _) if CV_ONLY_FUNCTIONS.contains(&f.name.as_str()) => {
                spots.push((f.span, format!("`{}` is a `.cv` function", f.name)))
            }
            ExprKind::Name(n) if n == "e" => {
                spots.push((x.span, "the constant `e` is `.cv` only".into()))
            }
            ExprKind::Index(_, ix) if ix.len() > 1 => {
                spots.push((x.span, "`A[i, j]` indexing is `.cv` only".into()))
            }
            ExprKind::Float(_) => {
                let t = text.get(x.span.range()).unwrap_or("");
                if t.starts_with('.') || t.ends_with('.') {
                    spots.push((x.span, format!("Blackbird does not read `{t}`")));
                }
            }
            _ => {}
        });
    }
    if let Some(sp) = nested_loop(&file.stmts, 0) {
        spots.push((sp, "Blackbird has no nested loops".into()));
    }
    if spots.is_empty() {
        return Vec::new();
    }
    spots.sort_by_key(|(s, _)| s.start);
    let (sp, why) = spots[0].clone();
    let mut d = Diagnostic::warning("W0008", "this `.cv` file is not valid Blackbird")
        .with_primary(sp, why)
        .with_note("rename it `.xbb` only after removing the `.cv` features");
    for (s, w) in spots.into_iter().skip(1).take(4) {
        d = d.with_secondary(s, w);
    }
    vec![d]
}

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
