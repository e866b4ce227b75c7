//! The syntax-level Blackbird 0.5 portability lints of `.xbb` files: what cvc reads but the
//! `blackbird` package (and so Strawberry Fields 0.23's `sf.load`) rejects as a syntax error.
//! The value-dependent ones (what SF computes differently) are in `ir/portability.rs`.

use crate::diag::Diagnostic;
use crate::source::Span;
use crate::syntax::ast::{File, Ident, StmtKind};

/// Words Blackbird 0.5's lexer reserves (`blackbirdLexer.literalNames` plus its `True` /
/// `False` literals): a variable so named is a syntax error there.
const BLACKBIRD_RESERVED: &[&str] = &[
    "for", "in", "pi", "name", "version", "target", "type", "include", "sqrt", "sin", "cos", "tan",
    "arcsin", "arccos", "arctan", "sinh", "cosh", "tanh", "arcsinh", "arccosh", "arctanh", "exp",
    "log", "array", "float", "complex", "int", "str", "bool", "True", "False",
];

/// True for Blackbird's program name: a letter, then letters, digits or `_`.
fn is_blackbird_name(s: &str) -> bool {
    let mut cs = s.chars();
    matches!(cs.next(), Some(c) if c.is_ascii_alphabetic())
        && cs.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// True for Blackbird's version number: digits `.` digits (`1.0`, not `1` or `1.0.0`).
fn is_blackbird_version(s: &str) -> bool {
    match s.split_once('.') {
        Some((a, b)) => {
            !a.is_empty()
                && !b.is_empty()
                && a.bytes().all(|c| c.is_ascii_digit())
                && b.bytes().all(|c| c.is_ascii_digit())
        }
        None => false,
    }
}

/// W0012 for a header Blackbird rejects.
fn header_warning(span: Span, message: String, label: &str, help: String) -> Diagnostic {
    Diagnostic::warning("W0012", message)
        .with_primary(span, label)
        .with_note("Blackbird 0.5 rejects the file with a syntax error, so Strawberry Fields 0.23 cannot load it")
        .with_help(help)
}

/// W0013 for a variable named with a word Blackbird reserves.
fn reserved_warning(id: &Ident, what: &str) -> Option<Diagnostic> {
    BLACKBIRD_RESERVED.contains(&id.name.as_str()).then(|| {
        Diagnostic::warning(
            "W0013",
            format!("`{}` is a reserved word in Blackbird", id.name),
        )
        .with_primary(id.span, format!("{what} named `{}`", id.name))
        .with_note("Blackbird 0.5 reads it as its keyword or built-in and rejects the file; Strawberry Fields 0.23 cannot load it")
        .with_help(format!("rename it, e.g. `{}_`", id.name))
    })
}

/// The Blackbird 0.5 syntax lints of one `.xbb` file's statements (headers, names, loops).
pub fn xbb_syntax_lints(file: &File) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    // the header order Blackbird's grammar fixes: name, version, target, type
    let rank = |k: &StmtKind| match k {
        StmtKind::Name(_) => Some((0, "name")),
        StmtKind::Version(..) => Some((1, "version")),
        StmtKind::Target(..) => Some((2, "target")),
        StmtKind::Type(..) => Some((3, "type")),
        _ => None,
    };
    let mut highest: Option<(u8, &str, Span)> = None;
    let mut seen = [false; 4];
    let mut in_body = false;
    for s in &file.stmts {
        let header = rank(&s.kind);
        // a header after the body, or a second one of a kind, is already E0107
        in_body |= header.is_none() && !matches!(s.kind, StmtKind::Include(..));
        if let Some((r, what)) = header.filter(|(r, _)| !in_body && !seen[*r as usize]) {
            seen[r as usize] = true;
            match highest {
                Some((h, prev, prev_span)) if r < h => out.push(
                    header_warning(
                        s.span,
                        format!("`{what}` comes after `{prev}`"),
                        "out of Blackbird's order",
                        "write the headers in the order `name`, `version`, `target`, `type`".into(),
                    )
                    .with_secondary(prev_span, format!("`{prev}` is here")),
                ),
                _ => highest = Some((r, what, s.span)),
            }
        }
        match &s.kind {
            StmtKind::Name(id) if !is_blackbird_name(&id.name) => out.push(header_warning(
                id.span,
                format!("Blackbird does not read the program name `{}`", id.name),
                "not a Blackbird name",
                format!(
                    "use a letter followed by letters, digits or `_`, e.g. `{}`",
                    blackbird_name_like(&id.name)
                ),
            )),
            StmtKind::Version(v, sp) if !is_blackbird_version(v) => out.push(header_warning(
                *sp,
                format!("Blackbird does not read the version `{v}`"),
                "not MAJOR.MINOR",
                "write the version as two numbers, e.g. `version 1.0`".into(),
            )),
            _ => {}
        }
    }
    loop_and_decl_lints(&file.stmts, &mut out);
    out
}

/// `my-prog` as `my_prog`: the nearest program name Blackbird reads.
pub fn blackbird_name_like(s: &str) -> String {
    let mut t: String = s
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !t.starts_with(|c: char| c.is_ascii_alphabetic()) {
        t.insert(0, 'p');
    }
    t
}

/// W0013 on declarations and loop variables, W0014 on untyped loop variables, recursively.
fn loop_and_decl_lints(stmts: &[crate::syntax::ast::Stmt], out: &mut Vec<Diagnostic>) {
    for s in stmts {
        match &s.kind {
            StmtKind::Decl { name, .. } => out.extend(reserved_warning(name, "a variable")),
            StmtKind::For { ty, var, body, .. } => {
                out.extend(reserved_warning(var, "a loop variable"));
                if ty.is_none() {
                    out.push(
                        Diagnostic::warning("W0014", format!("the loop variable `{}` has no type", var.name))
                            .with_primary(var.span, "Blackbird needs `int` (or another type) here")
                            .with_note("Blackbird 0.5 rejects an untyped loop variable with a syntax error; Strawberry Fields 0.23 cannot load the file")
                            .with_help(format!("write `for int {} in ...`", var.name)),
                    );
                }
                loop_and_decl_lints(body, out);
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_versions_follow_blackbirds_grammar() {
        // accepted and rejected by blackbird 0.5.0 (`blackbird.loads`)
        for ok in ["a", "a_1", "A", "tdm"] {
            assert!(is_blackbird_name(ok), "{ok}");
        }
        for bad in ["_a", "1a", "a.b", "my-prog", ""] {
            assert!(!is_blackbird_name(bad), "{bad}");
        }
        for ok in ["1.0", "2.5", "10.0", "1.10", "01.0"] {
            assert!(is_blackbird_version(ok), "{ok}");
        }
        for bad in ["1", "1.0.0", ".1", "1.", "a.b", ""] {
            assert!(!is_blackbird_version(bad), "{bad}");
        }
        assert_eq!(blackbird_name_like("my-prog"), "my_prog");
        assert_eq!(blackbird_name_like("1a"), "p1a");
    }
}
