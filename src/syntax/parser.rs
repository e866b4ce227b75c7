//! The parser (the only chumsky user): splits tokens into logical lines, builds indented
//! blocks by hand, and parses each line's statement with chumsky. Errors are per line, so one
//! run reports every error and keeps the statements that did parse.

use super::ast::*;
use super::token::{lex, Tok, Token};
use crate::diag::Diagnostic;
use crate::source::{FileId, Span};
use chumsky::prelude::*;
use std::fmt;

mod grammar;
use grammar::*;

/// Which reading of the source: Blackbird-compatible `.xbb` or native `.cv` (§3 of the
/// language brief: the unary-minus precedence differs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dialect {
    Xbb,
    Cv,
}

/// Most tokens one line may hold (bounds the parser's and checker's recursion depth).
pub const MAX_LINE_TOKENS: usize = 4000;
/// Deepest nesting of indented blocks (`for`, `def` bodies) the parser builds; lowering
/// allows 16 levels of loops and defs, so this only bounds the recursion of adversarial files.
pub const MAX_BLOCK_DEPTH: usize = 64;

/// A token as chumsky sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct T<'s> {
    tok: Tok,
    text: &'s str,
}

impl fmt::Display for T<'_> {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self.tok {
            Tok::Newline => write!(f, "end of line"),
            _ => write!(f, "`{}`", self.text),
        }
    }
}

type Err<'a, 's> = extra::Err<Rich<'a, T<'s>>>;
type In<'a, 's> = &'a [T<'s>];

/// One line: its indentation and tokens (a statement never spans lines, as in Blackbird, so
/// an unclosed bracket costs one line, not the rest of the file).
struct Line<'s> {
    indent: &'s str,
    toks: Vec<Token<'s>>,
    /// A character the lexer rejected is on this line (already reported): not parsed, so
    /// one bad character gives one error.
    lex_error: bool,
}

/// Parses one file. Always returns a (possibly partial) tree plus every syntax error found.
pub fn parse(file: FileId, src: &str, dialect: Dialect) -> (File, Vec<Diagnostic>) {
    let mut p = P {
        file,
        src,
        dialect,
        diags: Vec::new(),
        levels: Vec::new(),
    };
    let lines = p.split_lines(lex(src));
    let mut idx = 0;
    let stmts = p.block(&lines, &mut idx, "");
    (File { stmts }, p.diags)
}

/// Parses a lone expression (used for quoted numbers `"0.5*pi"` and tests); `None` if it is
/// not exactly one valid expression.
pub fn parse_expr_text(file: FileId, text: &str, offset: usize, dialect: Dialect) -> Option<Expr> {
    let toks: Vec<Token> = lex(text)
        .into_iter()
        .filter(|t| t.tok != Tok::Newline)
        .map(|t| Token {
            start: t.start + offset,
            end: t.end + offset,
            ..t
        })
        .collect();
    if toks.is_empty() {
        return None;
    }
    let ts: Vec<T> = toks
        .iter()
        .map(|t| T {
            tok: t.tok,
            text: t.text,
        })
        .collect();
    let parser = expr_parser(dialect).then_ignore(end());
    let out = parser.parse(&ts[..]).into_result().ok()?;
    let p = P {
        file,
        src: text,
        dialect,
        diags: Vec::new(),
        levels: Vec::new(),
    };
    Some(p.fix_expr(out, &toks))
}

/// A character for a message: quoted when it is visible, by code point and name when not
/// (a byte-order mark, a NUL byte, other control or invisible characters).
fn describe_char(text: &str) -> String {
    let mut chars = text.chars();
    let (Some(c), None) = (chars.next(), chars.next()) else {
        return format!("`{text}`");
    };
    let what = match c {
        '\u{feff}' => "a byte-order mark",
        '\0' => "a NUL byte",
        c if c.is_control() => "a control character",
        '\u{200b}'..='\u{200f}' | '\u{2028}'..='\u{202e}' | '\u{2060}'..='\u{2064}' => {
            "an invisible character"
        }
        c if c.is_whitespace() => "a non-ASCII blank",
        _ => return format!("`{c}`"),
    };
    format!("U+{:04X} ({what})", c as u32)
}

struct P<'s> {
    file: FileId,
    src: &'s str,
    dialect: Dialect,
    diags: Vec<Diagnostic>,
    /// Indentation of the enclosing blocks, outermost first.
    levels: Vec<String>,
}

/// Statement forms recognised from a line's first tokens.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Form {
    Name,
    Version,
    Target,
    Type,
    Include,
    Decl,
    For,
    Input,
    Param,
    Let,
    Output,
    Def,
    Op,
}

impl<'s> P<'s> {
    fn span(&self, start: usize, end: usize) -> Span {
        Span::new(self.file, start, end)
    }

    fn split_lines(&mut self, toks: Vec<Token<'s>>) -> Vec<Line<'s>> {
        let mut lines = Vec::new();
        let mut cur: Vec<Token<'s>> = Vec::new();
        let mut bad = false;
        for t in toks {
            match t.tok {
                Tok::Newline => {
                    if !cur.is_empty() {
                        lines.push(self.make_line(std::mem::take(&mut cur), bad));
                    }
                    bad = false;
                    continue;
                }
                Tok::Error => {
                    let mut diagnostic = Diagnostic::error(
                        "E0102",
                        format!("unexpected character {}", describe_char(t.text)),
                    )
                    .with_primary(self.span(t.start, t.end), "not part of the language");
                    if t.text == "\u{feff}" {
                        diagnostic =
                            diagnostic.with_help("save the file without a byte-order mark");
                    }
                    self.diags.push(diagnostic);
                    bad = true;
                    continue;
                }
                Tok::BadStr => {
                    self.diags.push(
                        Diagnostic::error("E0102", "unterminated string")
                            .with_primary(
                                self.span(t.start, t.end),
                                "this string has no closing `\"`",
                            )
                            .with_help("strings end on the same line with `\"`"),
                    );
                    bad = true;
                    continue;
                }
                _ => {}
            }
            cur.push(t);
        }
        if !cur.is_empty() {
            lines.push(self.make_line(cur, bad));
        }
        lines
    }

    fn make_line(&self, toks: Vec<Token<'s>>, lex_error: bool) -> Line<'s> {
        let first = toks[0].start;
        let line_start = self.src[..first].rfind('\n').map(|i| i + 1).unwrap_or(0);
        let indent = &self.src[line_start..first];
        Line {
            indent,
            toks,
            lex_error,
        }
    }

    fn line_span(&self, l: &Line) -> Span {
        let a = l.toks.first().map(|t| t.start).unwrap_or(0);
        let b = l.toks.last().map(|t| t.end).unwrap_or(a);
        self.span(a, b)
    }

    /// Statements of one block whose lines have exactly `indent`. A block nested more than
    /// [`MAX_BLOCK_DEPTH`] deep is skipped whole with E0302, so no later walk of the tree
    /// (lints, lowering, dropping it) recurses deeper than that.
    fn block(&mut self, lines: &[Line<'s>], idx: &mut usize, indent: &str) -> Vec<Stmt> {
        if self.levels.len() > MAX_BLOCK_DEPTH {
            let span = lines
                .get(*idx)
                .map(|l| self.line_span(l))
                .unwrap_or_default();
            self.diags.push(
                Diagnostic::error(
                    "E0302",
                    format!("blocks are nested more than {MAX_BLOCK_DEPTH} deep"),
                )
                .with_primary(span, "too deeply nested")
                .with_help("move the inner loops into a `def`, or unroll a level by hand"),
            );
            while lines
                .get(*idx)
                .is_some_and(|l| l.indent.starts_with(indent))
            {
                *idx += 1;
            }
            return Vec::new();
        }
        self.levels.push(indent.to_string());
        let out = self.block_inner(lines, idx, indent);
        self.levels.pop();
        out
    }

    fn block_inner(&mut self, lines: &[Line<'s>], idx: &mut usize, indent: &str) -> Vec<Stmt> {
        let mut out = Vec::new();
        while *idx < lines.len() {
            let line = &lines[*idx];
            if line.indent != indent {
                if line.indent.len() < indent.len() || !line.indent.starts_with(indent) {
                    // end of this block (the caller checks that the dedent matches a level)
                    if !indent.starts_with(line.indent)
                        || !self.levels.iter().any(|l| l == line.indent)
                    {
                        let sp = self.line_span(line);
                        self.diags.push(
                            Diagnostic::error(
                                "E0103",
                                "indentation does not match any outer block",
                            )
                            .with_primary(sp, "this line's indentation")
                            .with_help("use the same blanks as the lines of the enclosing block"),
                        );
                        // treat it as part of this block to keep going
                        *idx += 1;
                        if let Some(s) = self.statement(lines, idx, line, indent) {
                            out.push(s);
                        }
                        continue;
                    }
                    break;
                }
                let sp = self.line_span(line);
                self.diags.push(
                    Diagnostic::error("E0104", "unexpected indentation")
                        .with_primary(sp, "this line is indented but no block starts above it")
                        .with_help("only the bodies of `for`, `def` and array rows are indented"),
                );
                let deeper = line.indent;
                let nested = self.block(lines, idx, deeper);
                out.extend(nested);
                continue;
            }
            *idx += 1;
            if let Some(s) = self.statement(lines, idx, line, indent) {
                out.push(s);
            }
        }
        out
    }

    /// The indented lines after a block header, if any: their indentation.
    fn body_indent(&self, lines: &[Line<'s>], idx: usize, indent: &str) -> Option<&'s str> {
        let next = lines.get(idx)?;
        (next.indent.len() > indent.len() && next.indent.starts_with(indent)).then_some(next.indent)
    }

    fn classify(&self, t: &[Token<'s>]) -> Form {
        let word = |i: usize| t.get(i).filter(|x| x.tok == Tok::Ident).map(|x| x.text);
        let is = |i: usize, k: Tok| t.get(i).map(|x| x.tok == k).unwrap_or(false);
        let has = |k: Tok| t.iter().any(|x| x.tok == k);
        let first = word(0).unwrap_or("");
        match first {
            "name" if t.len() >= 2 && !has(Tok::Pipe) && !has(Tok::Eq) => Form::Name,
            "version" if t.len() >= 2 && !has(Tok::Pipe) && !has(Tok::Eq) => Form::Version,
            "target" if word(1).is_some() && !has(Tok::Pipe) => Form::Target,
            "type" if word(1).is_some() && !has(Tok::Pipe) => Form::Type,
            "include" if is(1, Tok::Str) => Form::Include,
            "for" if word(1).is_some() => Form::For,
            "input" if word(1).is_some() && !has(Tok::Pipe) && !has(Tok::Eq) => Form::Input,
            "param" if word(1).is_some() && has(Tok::Tilde) => Form::Param,
            "let" if word(1).is_some() && is(2, Tok::Eq) => Form::Let,
            "output" if word(1).is_some() && is(2, Tok::Eq) => Form::Output,
            "def" if word(1).is_some() && is(2, Tok::LParen) => Form::Def,
            _ if TypeName::from_name(first).is_some() && word(1).is_some() => Form::Decl,
            _ => Form::Op,
        }
    }

    fn statement(
        &mut self,
        lines: &[Line<'s>],
        idx: &mut usize,
        line: &Line<'s>,
        indent: &str,
    ) -> Option<Stmt> {
        let toks = &line.toks;
        if toks.len() > MAX_LINE_TOKENS {
            let sp = self.line_span(line);
            self.diags.push(
                Diagnostic::error("E0109", format!("this line has {} tokens, more than the {MAX_LINE_TOKENS} one statement may have", toks.len()))
                    .with_primary(sp, "too long")
                    .with_help("split the expression with `let` or a declaration"),
            );
        }
        if line.lex_error || toks.is_empty() || toks.len() > MAX_LINE_TOKENS {
            // skip an indented body too, so its lines do not count as unexpected indentation
            while *idx < lines.len()
                && lines[*idx].indent.len() > indent.len()
                && lines[*idx].indent.starts_with(indent)
            {
                *idx += 1;
            }
            return None;
        }
        let form = self.classify(toks);
        let span = self.line_span(line);
        let ts: Vec<T<'s>> = toks
            .iter()
            .map(|t| T {
                tok: t.tok,
                text: t.text,
            })
            .collect();
        let d = self.dialect;
        let kind = match form {
            Form::Name | Form::Version => {
                let a = toks[1].start;
                let b = toks[toks.len() - 1].end;
                let text = self.src[a..b].to_string();
                if form == Form::Name {
                    StmtKind::Name(Ident {
                        name: text,
                        span: self.span(a, b),
                    })
                } else {
                    StmtKind::Version(text, self.span(a, b))
                }
            }
            Form::Include => {
                if toks.len() > 2 {
                    self.unexpected_trailing(&toks[2], "after the included file's name");
                }
                let t = &toks[1];
                StmtKind::Include(
                    t.text[1..t.text.len() - 1].to_string(),
                    self.span(t.start, t.end),
                )
            }
            Form::Target | Form::Type => {
                let opt = ident()
                    .then_ignore(tok(Tok::Eq))
                    .then(expr_parser(d))
                    .separated_by(tok(Tok::Comma))
                    .allow_trailing()
                    .collect::<Vec<_>>()
                    .delimited_by(tok(Tok::LParen), tok(Tok::RParen));
                let p = any()
                    .ignore_then(ident())
                    .then(opt.or_not())
                    .then_ignore(end());
                let (name, opts) = self.run(p, &ts, toks)?;
                let name = self.fix_ident(name, toks);
                let opts = opts
                    .unwrap_or_default()
                    .into_iter()
                    .map(|(k, v)| (self.fix_ident(k, toks), self.fix_expr(v, toks)))
                    .collect();
                if form == Form::Target {
                    StmtKind::Target(name, opts)
                } else {
                    StmtKind::Type(name, opts)
                }
            }
            Form::Decl => {
                let shape = expr_parser(d)
                    .separated_by(tok(Tok::Comma))
                    .allow_trailing()
                    .collect::<Vec<_>>()
                    .delimited_by(tok(Tok::LBracket), tok(Tok::RBracket));
                let p = ident()
                    .then(kw("array").or_not())
                    .then(ident())
                    .then(shape.or_not())
                    .then_ignore(tok(Tok::Eq))
                    .then(expr_parser(d).or_not())
                    .then_ignore(end());
                let ((((ty, arr), name), shape), value) = self.run(p, &ts, toks)?;
                let ty = TypeName::from_name(&ty.name).unwrap_or(TypeName::Float);
                let name = self.fix_ident(name, toks);
                let shape = shape.map(|v| v.into_iter().map(|e| self.fix_expr(e, toks)).collect());
                let value = match value {
                    Some(e) => DeclValue::Expr(self.fix_expr(e, toks)),
                    None => {
                        let rows = self.rows(lines, idx, indent, span);
                        DeclValue::Rows(rows)
                    }
                };
                StmtKind::Decl {
                    ty,
                    array: arr.is_some(),
                    name,
                    shape,
                    value,
                }
            }
            Form::For => {
                let range = expr_parser(d)
                    .then_ignore(tok(Tok::Colon))
                    .then(expr_parser(d))
                    .then(tok(Tok::Colon).ignore_then(expr_parser(d)).or_not())
                    .map(|((a, b), c)| (Some((a, b, c)), None));
                let list = expr_parser(d)
                    .separated_by(tok(Tok::Comma))
                    .allow_trailing()
                    .collect::<Vec<_>>()
                    .delimited_by(tok(Tok::LBracket), tok(Tok::RBracket))
                    .map(|v| (None, Some(v)));
                let ty = any()
                    .filter(|t: &T| t.tok == Tok::Ident && TypeName::from_name(t.text).is_some())
                    .map(|t: T| TypeName::from_name(t.text));
                let p = kw("for")
                    .ignore_then(ty.or_not())
                    .then(ident())
                    .then_ignore(kw("in"))
                    .then(range.or(list))
                    .then_ignore(end());
                let ((ty, var), iter) = self.run(p, &ts, toks)?;
                let var = self.fix_ident(var, toks);
                let iter = match iter {
                    (Some((a, b, c)), _) => LoopIter::Range(Box::new((
                        self.fix_expr(a, toks),
                        self.fix_expr(b, toks),
                        c.map(|c| self.fix_expr(c, toks)),
                    ))),
                    (_, Some(v)) => {
                        LoopIter::List(v.into_iter().map(|e| self.fix_expr(e, toks)).collect())
                    }
                    _ => LoopIter::List(Vec::new()),
                };
                let body = self.body(lines, idx, indent, span, "for loop");
                StmtKind::For {
                    ty: ty.flatten(),
                    var,
                    iter,
                    body,
                }
            }
            Form::Input => {
                let p = any()
                    .ignore_then(ident())
                    .then(shape_parser(d).or_not())
                    .then_ignore(end());
                let (name, shape) = self.run(p, &ts, toks)?;
                StmtKind::Input {
                    name: self.fix_ident(name, toks),
                    shape: shape
                        .unwrap_or_default()
                        .into_iter()
                        .map(|e| self.fix_expr(e, toks))
                        .collect(),
                }
            }
            Form::Param => {
                let init = ident().then(
                    expr_parser(d)
                        .separated_by(tok(Tok::Comma))
                        .allow_trailing()
                        .collect::<Vec<_>>()
                        .delimited_by(tok(Tok::LParen), tok(Tok::RParen))
                        .or_not(),
                );
                let p = any()
                    .ignore_then(ident())
                    .then(shape_parser(d).or_not())
                    .then_ignore(tok(Tok::Tilde))
                    .then(init.map_with(|x, e| (x, e.span())))
                    .then_ignore(end());
                let ((name, shape), ((iname, iargs), ispan_)) = self.run(p, &ts, toks)?;
                let init = Init {
                    name: self.fix_ident(iname, toks),
                    args: iargs
                        .unwrap_or_default()
                        .into_iter()
                        .map(|e| self.fix_expr(e, toks))
                        .collect(),
                    span: self.tok_span(ispan_.start, ispan_.end, toks),
                };
                StmtKind::Param {
                    name: self.fix_ident(name, toks),
                    shape: shape
                        .unwrap_or_default()
                        .into_iter()
                        .map(|e| self.fix_expr(e, toks))
                        .collect(),
                    init,
                }
            }
            Form::Let | Form::Output => {
                let p = any()
                    .ignore_then(ident())
                    .then_ignore(tok(Tok::Eq))
                    .then(expr_parser(d))
                    .then_ignore(end());
                let (name, value) = self.run(p, &ts, toks)?;
                let name = self.fix_ident(name, toks);
                let value = self.fix_expr(value, toks);
                if form == Form::Let {
                    StmtKind::Let { name, value }
                } else {
                    StmtKind::Output { name, value }
                }
            }
            Form::Def => {
                let names = ident()
                    .separated_by(tok(Tok::Comma))
                    .allow_trailing()
                    .collect::<Vec<_>>();
                let modes = choice((
                    names
                        .clone()
                        .delimited_by(tok(Tok::LBracket), tok(Tok::RBracket)),
                    names
                        .clone()
                        .delimited_by(tok(Tok::LParen), tok(Tok::RParen)),
                    ident()
                        .separated_by(tok(Tok::Comma))
                        .at_least(1)
                        .collect::<Vec<_>>(),
                ));
                let p = any()
                    .ignore_then(ident())
                    .then(names.delimited_by(tok(Tok::LParen), tok(Tok::RParen)))
                    .then_ignore(tok(Tok::Pipe))
                    .then(modes)
                    .then_ignore(end());
                let ((name, params), modes) = self.run(p, &ts, toks)?;
                let body = self.body(lines, idx, indent, span, "def");
                StmtKind::Def {
                    name: self.fix_ident(name, toks),
                    params: params
                        .into_iter()
                        .map(|i| self.fix_ident(i, toks))
                        .collect(),
                    modes: modes.into_iter().map(|i| self.fix_ident(i, toks)).collect(),
                    body,
                }
            }
            Form::Op => {
                let e = expr_parser(d);
                let arg = ident()
                    .then_ignore(tok(Tok::Eq))
                    .then(e.clone())
                    .map(|(k, v)| OpArg::Keyword(k, v))
                    .or(e.clone().map(OpArg::Positional));
                let args = arg
                    .separated_by(tok(Tok::Comma))
                    .allow_trailing()
                    .collect::<Vec<_>>()
                    .delimited_by(tok(Tok::LParen), tok(Tok::RParen));
                let list = e
                    .clone()
                    .separated_by(tok(Tok::Comma))
                    .allow_trailing()
                    .collect::<Vec<_>>();
                let modes = choice((
                    list.clone()
                        .delimited_by(tok(Tok::LBracket), tok(Tok::RBracket))
                        .then_ignore(end()),
                    list.clone()
                        .delimited_by(tok(Tok::LParen), tok(Tok::RParen))
                        .then_ignore(end()),
                    e.clone()
                        .separated_by(tok(Tok::Comma))
                        .at_least(1)
                        .collect::<Vec<_>>()
                        .then_ignore(end()),
                ))
                .labelled("modes");
                let p = ident()
                    .labelled("an operation name")
                    .then(args.or_not())
                    .then_ignore(tok(Tok::Pipe))
                    .then(modes);
                let ((name, args), modes) = self.run(p, &ts, toks)?;
                StmtKind::Op {
                    name: self.fix_ident(name, toks),
                    args: args.map(|v| {
                        v.into_iter()
                            .map(|a| match a {
                                OpArg::Positional(e) => OpArg::Positional(self.fix_expr(e, toks)),
                                OpArg::Keyword(k, e) => {
                                    OpArg::Keyword(self.fix_ident(k, toks), self.fix_expr(e, toks))
                                }
                            })
                            .collect()
                    }),
                    modes: modes.into_iter().map(|e| self.fix_expr(e, toks)).collect(),
                }
            }
        };
        Some(Stmt { kind, span })
    }

    fn unexpected_trailing(&mut self, t: &Token, what: &str) {
        self.diags.push(
            Diagnostic::error(
                "E0101",
                format!("unexpected {} {what}", Tok::describe(&t.tok)),
            )
            .with_primary(self.span(t.start, t.end), "unexpected here"),
        );
    }

    /// The indented body of a `for` / `def`; skips it with an error when empty.
    fn body(
        &mut self,
        lines: &[Line<'s>],
        idx: &mut usize,
        indent: &str,
        span: Span,
        what: &str,
    ) -> Vec<Stmt> {
        match self.body_indent(lines, *idx, indent) {
            Some(bi) => self.block(lines, idx, bi),
            None => {
                self.diags.push(
                    Diagnostic::error("E0105", format!("this {what} has no body"))
                        .with_primary(span, "expected indented lines after this")
                        .with_help("indent the statements of the body under the header"),
                );
                Vec::new()
            }
        }
    }

    /// The indented rows of an array declaration `float array A =`.
    fn rows(
        &mut self,
        lines: &[Line<'s>],
        idx: &mut usize,
        indent: &str,
        span: Span,
    ) -> Vec<(Vec<Expr>, Span)> {
        let Some(bi) = self.body_indent(lines, *idx, indent) else {
            self.diags.push(
                Diagnostic::error("E0105", "this declaration has no value")
                    .with_primary(
                        span,
                        "expected a value after `=` or indented array rows below",
                    )
                    .with_help("write `= value`, or the array's rows indented on the lines below"),
            );
            return Vec::new();
        };
        let mut rows = Vec::new();
        while *idx < lines.len()
            && lines[*idx].indent.starts_with(bi)
            && lines[*idx].indent.len() >= bi.len()
        {
            let line = &lines[*idx];
            *idx += 1;
            let ts: Vec<T<'s>> = line
                .toks
                .iter()
                .map(|t| T {
                    tok: t.tok,
                    text: t.text,
                })
                .collect();
            let p = expr_parser(self.dialect)
                .separated_by(tok(Tok::Comma))
                .at_least(1)
                .allow_trailing()
                .collect::<Vec<_>>()
                .then_ignore(end());
            if let Some(v) = self.run(p, &ts, &line.toks) {
                let sp = self.line_span(line);
                let row = v
                    .into_iter()
                    .map(|e| self.fix_expr(e, &line.toks))
                    .collect();
                rows.push((row, sp));
            }
        }
        rows
    }

    /// Runs a line parser; on failure records a diagnostic and returns `None`.
    fn run<'a, O>(
        &mut self,
        p: impl Parser<'a, In<'a, 's>, O, Err<'a, 's>>,
        ts: &'a [T<'s>],
        toks: &[Token<'s>],
    ) -> Option<O>
    where
        's: 'a,
    {
        match p.parse(ts).into_result() {
            Ok(o) => Some(o),
            Err(errs) => {
                if let Some(e) = errs.into_iter().next() {
                    let d = self.rich_to_diag(&e, toks);
                    self.diags.push(d);
                }
                None
            }
        }
    }

    fn rich_to_diag(&self, e: &Rich<'_, T<'s>>, toks: &[Token<'s>]) -> Diagnostic {
        let s = e.span();
        let span = if s.start < toks.len() {
            self.tok_span(s.start, s.end.max(s.start + 1), toks)
        } else {
            let end = toks.last().map(|t| t.end).unwrap_or(0);
            self.span(end, end)
        };
        if let chumsky::error::RichReason::Custom(msg) = e.reason() {
            return Diagnostic::error("E0106", msg.clone()).with_primary(span, "here");
        }
        let found = match e.found() {
            Some(t) => format!("{t}"),
            None => "end of line".to_string(),
        };
        let mut expected: Vec<String> = e
            .expected()
            .filter_map(|p| match p {
                chumsky::error::RichPattern::Label(l) => Some(l.to_string()),
                chumsky::error::RichPattern::Token(t) => Some(t.tok.describe().to_string()),
                chumsky::error::RichPattern::EndOfInput => Some("end of line".to_string()),
                chumsky::error::RichPattern::Identifier(s) => Some(format!("`{s}`")),
                _ => None,
            })
            .collect();
        expected.sort();
        expected.dedup();
        let exp = match expected.len() {
            0 => String::new(),
            1 => format!("expected {}", expected[0]),
            _ => {
                let last = expected.pop().unwrap_or_default();
                format!("expected {} or {}", expected.join(", "), last)
            }
        };
        let mut d = Diagnostic::error("E0101", format!("syntax error: unexpected {found}"))
            .with_primary(
                span,
                if exp.is_empty() {
                    "unexpected here".to_string()
                } else {
                    exp
                },
            );
        if e.found().is_none() && toks.iter().any(|t| t.tok == Tok::LParen) {
            let opens = toks
                .iter()
                .filter(|t| matches!(t.tok, Tok::LParen | Tok::LBracket))
                .count();
            let closes = toks
                .iter()
                .filter(|t| matches!(t.tok, Tok::RParen | Tok::RBracket))
                .count();
            if opens > closes {
                d = d.with_help("a bracket opened on this line is never closed");
            }
        }
        if matches!(e.found(), Some(t) if t.tok == Tok::Comma)
            && toks.iter().all(|t| t.tok != Tok::Pipe)
        {
            d = d.with_note("an operation is written `Name(args) | modes`");
        }
        d
    }

    /// Byte span of the token-index range `[a, b)`.
    fn tok_span(&self, a: usize, b: usize, toks: &[Token]) -> Span {
        let n = toks.len();
        if n == 0 {
            return self.span(0, 0);
        }
        let a = a.min(n - 1);
        let b = b.clamp(a + 1, n);
        self.span(toks[a].start, toks[b - 1].end)
    }

    fn fix_ident(&self, mut id: Ident, toks: &[Token]) -> Ident {
        id.span = self.tok_span(id.span.start as usize, id.span.end as usize, toks);
        id
    }

    fn fix_expr(&self, mut e: Expr, toks: &[Token]) -> Expr {
        e.span = self.tok_span(e.span.start as usize, e.span.end as usize, toks);
        e.kind = match e.kind {
            ExprKind::Neg(a) => ExprKind::Neg(Box::new(self.fix_expr(*a, toks))),
            ExprKind::Pos(a) => ExprKind::Pos(Box::new(self.fix_expr(*a, toks))),
            ExprKind::Binary(op, a, b) => ExprKind::Binary(
                op,
                Box::new(self.fix_expr(*a, toks)),
                Box::new(self.fix_expr(*b, toks)),
            ),
            ExprKind::Call(id, args) => ExprKind::Call(
                self.fix_ident(id, toks),
                args.into_iter().map(|a| self.fix_expr(a, toks)).collect(),
            ),
            ExprKind::Index(b, ix) => ExprKind::Index(
                Box::new(self.fix_expr(*b, toks)),
                ix.into_iter().map(|a| self.fix_expr(a, toks)).collect(),
            ),
            ExprKind::List(v) => {
                ExprKind::List(v.into_iter().map(|a| self.fix_expr(a, toks)).collect())
            }
            k => k,
        };
        e
    }
}
