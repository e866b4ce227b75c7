//! The lints of language.md §5 that read the syntax tree: the precedence trap and Blackbird
//! portability of `.cv` files; and the default memory limit (the lints on the lowered
//! program, the memory guard among them, are in `ir/lints.rs`).

use crate::diag::Diagnostic;
use crate::sema::functions;
use crate::source::{SourceFile, Span};
use crate::syntax::ast::{
    BinOp, DeclValue, Expr as AExpr, ExprKind, File, LoopIter, OpArg, Stmt, StmtKind,
};
use crate::syntax::Dialect;

/// Default memory limit: 1 GiB, the same for `cvc check` (one state, the gate workspaces) and
/// `cvc run` (every buffer of the compiled circuit), so a file `check` accepts at the default
/// is not refused by `run` for the cutoff alone.
pub const DEFAULT_MAX_STATE_BYTES: u64 = 1 << 30;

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
    match dialect {
        Dialect::Cv => out.extend(portability(file, &exprs, text)),
        Dialect::Xbb => out.extend(crate::sema::portability::xbb_syntax_lints(file)),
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
            ExprKind::Call(f, _) if functions::is_cv_only(&f.name) => {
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
