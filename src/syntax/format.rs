//! The formatter behind `cvc fmt` and the language server: the canonical layout of a `.cv` /
//! `.xbb` file, rebuilt line by line from its tokens and comments, with the AST saying which
//! lines are header lines and array rows.
//!
//! The layout (documented for users in `docs/editors.md`):
//! - the leading header lines in the order `name`, `version`, `target`, `type`, `include`
//!   (each moving with the comment lines directly above it);
//! - four spaces per block level (loop and def bodies), array rows one level under their
//!   declaration;
//! - one space around `+ - * / = ~ |` and after `,`; none around `**`, `:` (ranges) and the
//!   `=` of keyword arguments (`phi=0.1`, `cutoff_dim=16`), none inside brackets, none after a
//!   unary sign; none around a `*` or `/` between two plain numbers or names (`pi/2`,
//!   `0.1*i`); calls and indexing hug their name (`Sgate(0.5)`, `th[l, 0]`);
//! - every token written as the user wrote it (numbers are never re-spelt);
//! - comments kept on their line, a trailing comment at least two blanks after the code and
//!   at its own column when the code still fits before it (aligned comment blocks stay
//!   aligned); runs of blank lines collapsed to one, none at the start or the end.
//!
//! Statements never span lines in this language, so a line-by-line rebuild cannot move a
//! token into another statement; the result is re-lexed and must give the same tokens in the
//! same order (after the header reorder), else the formatter refuses rather than guess.

use super::ast::{DeclValue, Stmt, StmtKind};
use super::parser::{parse, Dialect};
use super::token::{lex, Tok, Token};
use crate::diag::Diagnostic;
use crate::source::FileId;
use std::collections::HashSet;

/// Blanks per block level.
pub const INDENT: &str = "    ";

/// Why a file was not formatted.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The file does not parse; it is left as it is.
    #[error("the file has {} syntax error(s)", .0.len())]
    Syntax(Vec<Diagnostic>),
    /// The rebuilt text would not lex to the original tokens (a formatter bug, never written).
    #[error("internal formatter error: the layout of line {line} would change its tokens")]
    TokensChanged { line: usize },
}

/// One physical line of the source.
struct SrcLine<'s> {
    /// 0-based line number.
    number: usize,
    indent: &'s str,
    toks: Vec<Token<'s>>,
    /// `# ...` with trailing blanks removed.
    comment: Option<&'s str>,
    /// Character column (0-based) at which the comment started.
    comment_col: usize,
}

impl SrcLine<'_> {
    fn is_code(&self) -> bool {
        !self.toks.is_empty()
    }

    fn is_blank(&self) -> bool {
        self.toks.is_empty() && self.comment.is_none()
    }
}

/// A line of the output before indentation is applied.
struct OutLine<'a, 's> {
    src: &'a SrcLine<'s>,
    depth: usize,
}

/// Formats source text. A file with syntax errors gives [`FormatError::Syntax`] with them.
pub fn format_source(file: FileId, src: &str, dialect: Dialect) -> Result<String, FormatError> {
    let (ast, diags) = parse(file, src, dialect);
    let errors: Vec<Diagnostic> = diags.into_iter().filter(|d| d.is_error()).collect();
    if !errors.is_empty() {
        return Err(FormatError::Syntax(errors));
    }
    let line_starts = line_starts(src);
    let line_of = |offset: u32| match line_starts.binary_search(&(offset as usize)) {
        Ok(i) => i,
        Err(i) => i - 1,
    };
    let mut rows = HashSet::new();
    let mut header = Vec::new();
    collect_lines(&ast.stmts, &line_of, &mut rows, &mut header, true);
    let lines = split_lines(src, &line_starts);
    let depths = depths(&lines, &rows);
    let mut out: Vec<OutLine> = lines
        .iter()
        .zip(depths)
        .map(|(src, depth)| OutLine { src, depth })
        .collect();
    reorder_header(&mut out, &header);
    let text = render(&out);
    verify(&out, &text)?;
    Ok(text)
}

/// A unified diff of `old` against `new` (three lines of context), headed by `name`.
pub fn unified_diff(old: &str, new: &str, name: &str) -> String {
    similar::TextDiff::from_lines(old, new)
        .unified_diff()
        .context_radius(3)
        .header(
            &format!("{name}\t(original)"),
            &format!("{name}\t(formatted)"),
        )
        .to_string()
}

fn line_starts(src: &str) -> Vec<usize> {
    let mut v = vec![0];
    v.extend(src.match_indices('\n').map(|(i, _)| i + 1));
    v
}

/// Header rank: the order `name`, `version`, `target`, `type`, `include`.
fn header_rank(kind: &StmtKind) -> Option<u8> {
    Some(match kind {
        StmtKind::Name(_) => 0,
        StmtKind::Version(..) => 1,
        StmtKind::Target(..) => 2,
        StmtKind::Type(..) => 3,
        StmtKind::Include(..) => 4,
        _ => return None,
    })
}

/// Records the lines that are array rows and, for the top level, each header line's rank.
fn collect_lines(
    stmts: &[Stmt],
    line_of: &dyn Fn(u32) -> usize,
    rows: &mut HashSet<usize>,
    header: &mut Vec<(usize, u8)>,
    top: bool,
) {
    for s in stmts {
        if top {
            if let Some(r) = header_rank(&s.kind) {
                header.push((line_of(s.span.start), r));
            }
        }
        match &s.kind {
            StmtKind::Decl {
                value: DeclValue::Rows(rs),
                ..
            } => rows.extend(rs.iter().map(|(_, sp)| line_of(sp.start))),
            StmtKind::For { body, .. } | StmtKind::Def { body, .. } => {
                collect_lines(body, line_of, rows, header, false)
            }
            _ => {}
        }
    }
}

fn split_lines<'s>(src: &'s str, starts: &[usize]) -> Vec<SrcLine<'s>> {
    let toks: Vec<Token<'s>> = lex(src)
        .into_iter()
        .filter(|t| t.tok != Tok::Newline)
        .collect();
    let mut next = 0;
    let mut lines = Vec::with_capacity(starts.len());
    for (number, &ls) in starts.iter().enumerate() {
        let le = starts.get(number + 1).map(|&s| s - 1).unwrap_or(src.len());
        let mut line_toks = Vec::new();
        while next < toks.len() && toks[next].start < le {
            line_toks.push(toks[next].clone());
            next += 1;
        }
        let rest_from = line_toks.last().map(|t| t.end).unwrap_or(ls);
        let (comment, comment_col, hash) = match src[rest_from..le].find('#') {
            Some(h) => {
                let at = rest_from + h;
                (
                    Some(src[at..le].trim_end()),
                    src[ls..at].chars().count(),
                    Some(at),
                )
            }
            None => (None, 0, None),
        };
        let indent_end = line_toks.first().map(|t| t.start).or(hash).unwrap_or(ls);
        lines.push(SrcLine {
            number,
            indent: &src[ls..indent_end],
            toks: line_toks,
            comment,
            comment_col,
        });
    }
    lines
}

/// The block depth of every line. Code lines follow the indentation stack as the parser
/// reads it (a deeper line opens a level, a shallower one closes levels down to its own);
/// array rows sit one level under their declaration; a comment line takes the deepest level
/// around it (open before it or opened by the next code line) that its own indentation reaches.
fn depths(lines: &[SrcLine], rows: &HashSet<usize>) -> Vec<usize> {
    let mut out = vec![0; lines.len()];
    let mut stack: Vec<&str> = vec![""];
    let mut last_code_depth = 0;
    let mut pending: Vec<usize> = Vec::new();
    let width = |s: &str| s.chars().count();
    let assign = |pending: &mut Vec<usize>, out: &mut Vec<usize>, levels: &[&[&str]]| {
        for &i in pending.iter() {
            let w = width(lines[i].indent);
            let mut best = 0;
            for lv in levels {
                for (d, ind) in lv.iter().enumerate() {
                    if width(ind) <= w {
                        best = best.max(d);
                    }
                }
            }
            out[i] = best;
        }
        pending.clear();
    };
    for (i, l) in lines.iter().enumerate() {
        if !l.is_code() {
            if l.comment.is_some() {
                pending.push(i);
            }
            continue;
        }
        if rows.contains(&l.number) {
            out[i] = last_code_depth + 1;
            let before = stack.clone();
            let mut with_row = stack.clone();
            with_row.push(l.indent);
            assign(&mut pending, &mut out, &[&before, &with_row]);
            continue;
        }
        let before = stack.clone();
        loop {
            let top = stack.last().copied().unwrap_or("");
            if stack.is_empty() {
                stack.push(l.indent);
                break;
            }
            if l.indent == top {
                break;
            }
            if l.indent.starts_with(top) {
                stack.push(l.indent);
                break;
            }
            stack.pop();
        }
        out[i] = stack.len() - 1;
        last_code_depth = out[i];
        assign(&mut pending, &mut out, &[&before, &stack]);
    }
    let before = stack.clone();
    assign(&mut pending, &mut out, &[&before]);
    out
}

/// Puts the leading header lines in canonical order when they are not; each moves with the
/// comment lines directly above it, except that comments above the first one stay first.
fn reorder_header(out: &mut Vec<OutLine>, header: &[(usize, u8)]) {
    let rank_of = |line: usize| header.iter().find(|(l, _)| *l == line).map(|(_, r)| *r);
    // The region: lines up to the first code line that is not a header line.
    let end = out
        .iter()
        .position(|l| l.src.is_code() && rank_of(l.src.number).is_none())
        .unwrap_or(out.len());
    let ranks: Vec<u8> = out[..end]
        .iter()
        .filter_map(|l| rank_of(l.src.number))
        .collect();
    if ranks.windows(2).all(|w| w[0] <= w[1]) {
        return;
    }
    let region: Vec<OutLine> = out.drain(..end).collect();
    // Chunks: a header line with the comment lines directly above it.
    let mut lead = Vec::new();
    let mut chunks: Vec<(u8, Vec<OutLine>)> = Vec::new();
    let mut pending: Vec<OutLine> = Vec::new();
    let mut tail = Vec::new();
    for l in region {
        if l.src.is_code() {
            let r = rank_of(l.src.number).unwrap_or(u8::MAX);
            // comments above the first header line head the file and stay there
            if chunks.is_empty() {
                lead.append(&mut pending);
            }
            let mut chunk = std::mem::take(&mut pending);
            chunk.push(l);
            chunks.push((r, chunk));
        } else if l.src.is_blank() {
            if chunks.is_empty() {
                lead.append(&mut pending);
                lead.push(l);
            } else {
                tail.append(&mut pending);
                tail.push(l);
            }
        } else {
            pending.push(l);
        }
    }
    tail.append(&mut pending);
    chunks.sort_by_key(|(r, _)| *r);
    let mut rebuilt = lead;
    for (_, c) in chunks {
        rebuilt.extend(c);
    }
    rebuilt.extend(tail);
    out.splice(0..0, rebuilt);
}

fn render(out: &[OutLine]) -> String {
    let mut text = String::new();
    let mut blank_run = true; // true at the start: no leading blank lines
    for l in out {
        if l.src.is_blank() {
            if !blank_run {
                text.push('\n');
            }
            blank_run = true;
            continue;
        }
        blank_run = false;
        let indent = INDENT.repeat(l.depth);
        let code = render_tokens(&l.src.toks);
        text.push_str(&indent);
        text.push_str(&code);
        if let Some(c) = l.src.comment {
            if code.is_empty() {
                text.push_str(c);
            } else {
                let used = indent.len() + code.chars().count();
                let col = l.src.comment_col.max(used + 2);
                text.extend(std::iter::repeat_n(' ', col - used));
                text.push_str(c);
            }
        }
        text.push('\n');
    }
    // no blank lines at the end
    while text.ends_with("\n\n") {
        text.pop();
    }
    if text == "\n" {
        text.clear();
    }
    text
}

/// Whether a `+`/`-` at position `i` is a sign rather than a binary operator.
fn is_unary(toks: &[Token], i: usize, for_line: bool) -> bool {
    if i == 0 {
        return true;
    }
    let prev = &toks[i - 1];
    matches!(
        prev.tok,
        Tok::LParen
            | Tok::LBracket
            | Tok::Comma
            | Tok::Eq
            | Tok::Pipe
            | Tok::Colon
            | Tok::Tilde
            | Tok::Plus
            | Tok::Minus
            | Tok::Star
            | Tok::Slash
            | Tok::StarStar
    ) || (for_line && prev.tok == Tok::Ident && prev.text == "in")
}

/// Whether the `*` or `/` at `i` joins two plain atoms (`pi/2`, `0.1*i`) and so is written
/// without blanks; one with a bracketed or called operand is spaced (`sign(s) * (4/pi)`).
fn hugs(toks: &[Token], i: usize) -> bool {
    let atom = |k: Option<&Token>| {
        k.is_some_and(|t| {
            matches!(
                t.tok,
                Tok::Int | Tok::Float | Tok::Complex | Tok::Ident | Tok::Free
            )
        })
    };
    matches!(toks[i].tok, Tok::Star | Tok::Slash)
        && i > 0
        && atom(toks.get(i - 1))
        && atom(toks.get(i + 1))
        && !toks
            .get(i + 2)
            .is_some_and(|t| matches!(t.tok, Tok::LParen | Tok::LBracket))
}

/// One line's tokens with the canonical spacing (see the module docs).
fn render_tokens(toks: &[Token]) -> String {
    let first = toks.first().map(|t| t.text).unwrap_or("");
    let for_line = first == "for";
    let header_opts = matches!(first, "target" | "type");
    // `name` and `version` take one word each (`my-prog`, `1.0.0`) that the lexer splits into
    // several tokens: keep them as written, spaced only where the source had a space.
    let header_word = matches!(first, "name" | "version");
    let mut s = String::new();
    let mut depth = 0i32;
    let mut prev_unary = false;
    let hug: Vec<bool> = (0..toks.len()).map(|i| hugs(toks, i)).collect();
    for (i, t) in toks.iter().enumerate() {
        if i > 0 {
            let prev = &toks[i - 1];
            let space = match (prev.tok, t.tok) {
                _ if header_word && i > 1 => prev.end != t.start,
                (_, Tok::Comma | Tok::RParen | Tok::RBracket) => false,
                (Tok::LParen | Tok::LBracket, _) => false,
                (Tok::Colon, _) | (_, Tok::Colon) => false,
                (Tok::StarStar, _) | (_, Tok::StarStar) => false,
                _ if prev_unary => false,
                (Tok::Star | Tok::Slash, _) => !hug[i - 1],
                (_, Tok::Star | Tok::Slash) => !hug[i],
                (Tok::Eq, _) | (_, Tok::Eq) => depth == 0,
                (Tok::Ident | Tok::RParen | Tok::RBracket, Tok::LParen) => header_opts && i == 2,
                (Tok::Ident, Tok::LBracket) => for_line && prev.text == "in",
                (Tok::RParen | Tok::RBracket, Tok::LBracket) => false,
                _ => true,
            };
            if space {
                s.push(' ');
            }
        }
        s.push_str(t.text);
        prev_unary = matches!(t.tok, Tok::Plus | Tok::Minus) && is_unary(toks, i, for_line);
        match t.tok {
            Tok::LParen | Tok::LBracket => depth += 1,
            Tok::RParen | Tok::RBracket => depth -= 1,
            _ => {}
        }
    }
    s
}

/// Re-lexes the output and checks it holds the same tokens, line for line.
fn verify(out: &[OutLine], text: &str) -> Result<(), FormatError> {
    let got: Vec<Token> = lex(text)
        .into_iter()
        .filter(|t| t.tok != Tok::Newline)
        .collect();
    let mut k = 0;
    for l in out {
        for t in &l.src.toks {
            match got.get(k) {
                Some(g) if g.tok == t.tok && g.text == t.text => k += 1,
                _ => {
                    return Err(FormatError::TokensChanged {
                        line: l.src.number + 1,
                    })
                }
            }
        }
    }
    if k != got.len() {
        return Err(FormatError::TokensChanged {
            line: out.last().map(|l| l.src.number + 1).unwrap_or(1),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(s: &str) -> String {
        format_source(FileId(0), s, Dialect::Cv).expect("formats")
    }

    #[test]
    fn spacing_around_operators_commas_and_pipes() {
        assert_eq!(
            fmt("Sgate(0.5,0.1)|0\nBSgate( pi/4 ,0 ) | [0,1]\n"),
            "Sgate(0.5, 0.1) | 0\nBSgate(pi/4, 0) | [0, 1]\n"
        );
        assert_eq!(
            fmt("let x = -a**2*b+c[1,2] / 2*f(x)\n"),
            "let x = -a**2*b + c[1, 2] / 2 * f(x)\n"
        );
        assert_eq!(
            fmt("target fock(cutoff_dim = 16)\n"),
            "target fock (cutoff_dim=16)\n"
        );
        assert_eq!(
            fmt("for float t in [0.1,-0.2]\n  Rgate(t)|0\n"),
            "for float t in [0.1, -0.2]\n    Rgate(t) | 0\n"
        );
        assert_eq!(
            fmt("Dgate(1e-07 , -0.43e-4+0.912j)|0\n"),
            "Dgate(1e-07, -0.43e-4+0.912j) | 0\n"
        );
    }

    #[test]
    fn header_words_keep_their_spelling() {
        let src = "name my-prog\nversion 1.0.0\ntarget fock (cutoff_dim=4)\n\nVac | 0\n";
        let got = format_source(FileId(0), src, Dialect::Xbb).unwrap();
        assert_eq!(got, src);
    }

    #[test]
    fn indentation_comments_and_blank_lines() {
        let src = "\n\nname a  # n\nversion 1.0\n\n\n\nfor int i in 0:2\n\t# body\n\tfor int j in 0:2\n\t\tRgate(0.1*i)|j\nfloat array A =\n  1, 2\n      3, 4\n# end\n\n";
        let want = "name a  # n\nversion 1.0\n\nfor int i in 0:2\n    # body\n    for int j in 0:2\n        Rgate(0.1*i) | j\nfloat array A =\n    1, 2\n    3, 4\n# end\n";
        assert_eq!(fmt(src), want);
        assert_eq!(fmt(want), want);
    }

    #[test]
    fn header_is_put_in_order_with_its_comments() {
        let src =
            "# file\n\nversion 1.0\n# the name\nname a\ntarget fock (cutoff_dim=4)\n\nVac | 0\n";
        assert_eq!(
            fmt(src),
            "# file\n\n# the name\nname a\nversion 1.0\ntarget fock (cutoff_dim=4)\n\nVac | 0\n"
        );
    }

    #[test]
    fn aligned_trailing_comments_keep_their_column() {
        let src = "input s[2]      # a\nparam th[3]~zeros # b\n";
        assert_eq!(fmt(src), "input s[2]      # a\nparam th[3] ~ zeros  # b\n");
    }

    #[test]
    fn syntax_errors_refuse() {
        assert!(matches!(
            format_source(FileId(0), "Sgate(0.5 | 0\n", Dialect::Cv),
            Err(FormatError::Syntax(_))
        ));
    }
}
