//! Tokens of `.cv` / `.xbb` source (the only logos user): numbers, complex literals with the
//! sign inside the token, `{free}` parameters, strings, names, punctuation, newlines.

use logos::Logos;

/// One token. Comments and blanks are skipped; newlines are kept because statements are
/// line-based (indentation is read from the source text by the parser's line splitter).
#[derive(Logos, Clone, Copy, Debug, PartialEq, Eq)]
#[logos(skip r"[ \t\f\r]+")]
#[logos(skip(r"#[^\n]*", allow_greedy = true))]
pub enum Tok {
    #[token("\n")]
    Newline,

    /// `1`, `42`.
    #[regex(r"[0-9]+", priority = 3)]
    Int,
    /// `1.0`, `.5`, `5.`, `1e-07`, `3E+20`.
    #[regex(r"([0-9]+\.[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?|[0-9]+[eE][+-]?[0-9]+")]
    Float,
    /// `2j`, `0.5+0.1j`, `1e-3-2e-4j`: Blackbird's COMPLEX token. A leading `-` is a separate
    /// token; the parser folds it into the real part (`-0.5+0.1j` is `(-0.5) + 0.1i`).
    #[regex(r"(([0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)([eE][+-]?[0-9]+)?[+-])?([0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)([eE][+-]?[0-9]+)?[jJ]")]
    Complex,
    /// `"text"` (no escapes, as Blackbird).
    #[regex(r#""[^"\n]*""#)]
    Str,
    /// An unterminated string: reported by the parser.
    #[regex(r#""[^"\n]*"#, priority = 1)]
    BadStr,
    /// `{alpha}`: a free (template) parameter.
    #[regex(r"\{[ \t]*[A-Za-z_][A-Za-z0-9_]*[ \t]*\}")]
    Free,
    #[regex(r"[A-Za-z_][A-Za-z0-9_]*")]
    Ident,

    #[token("(")]
    LParen,
    #[token(")")]
    RParen,
    #[token("[")]
    LBracket,
    #[token("]")]
    RBracket,
    #[token("{")]
    LBrace,
    #[token("}")]
    RBrace,
    #[token(",")]
    Comma,
    #[token("|")]
    Pipe,
    #[token("=")]
    Eq,
    #[token(":")]
    Colon,
    #[token("~")]
    Tilde,
    #[token("+")]
    Plus,
    #[token("-")]
    Minus,
    #[token("**")]
    StarStar,
    #[token("*")]
    Star,
    #[token("/")]
    Slash,
    /// Any character no other token accepts (reported by the parser, lexing goes on).
    Error,
}

impl Tok {
    /// How the token reads in messages ("expected `)`").
    pub fn describe(&self) -> &'static str {
        match self {
            Tok::Newline => "end of line",
            Tok::Int => "an integer",
            Tok::Float => "a number",
            Tok::Complex => "a complex number",
            Tok::Str | Tok::BadStr => "a string",
            Tok::Free => "a free parameter",
            Tok::Ident => "a name",
            Tok::LParen => "`(`",
            Tok::RParen => "`)`",
            Tok::LBracket => "`[`",
            Tok::RBracket => "`]`",
            Tok::LBrace => "`{`",
            Tok::RBrace => "`}`",
            Tok::Comma => "`,`",
            Tok::Pipe => "`|`",
            Tok::Eq => "`=`",
            Tok::Colon => "`:`",
            Tok::Tilde => "`~`",
            Tok::Plus => "`+`",
            Tok::Minus => "`-`",
            Tok::StarStar => "`**`",
            Tok::Star => "`*`",
            Tok::Slash => "`/`",
            Tok::Error => "an unknown character",
        }
    }
}

/// A token with its byte range and text.
#[derive(Clone, Debug, PartialEq)]
pub struct Token<'s> {
    pub tok: Tok,
    pub text: &'s str,
    pub start: usize,
    pub end: usize,
}

/// Lexes a whole file; never fails (bad characters become [`Tok::Error`]).
pub fn lex(src: &str) -> Vec<Token<'_>> {
    let mut lexer = Tok::lexer(src);
    let mut out = Vec::new();
    while let Some(res) = lexer.next() {
        let span = lexer.span();
        let tok = res.unwrap_or(Tok::Error);
        out.push(Token {
            tok,
            text: &src[span.clone()],
            start: span.start,
            end: span.end,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(s: &str) -> Vec<Tok> {
        lex(s).into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn numbers_and_complex() {
        assert_eq!(
            kinds("1 1.0 .5 5. 1e-07"),
            vec![Tok::Int, Tok::Float, Tok::Float, Tok::Float, Tok::Float]
        );
        assert_eq!(kinds("0.5+0.1j"), vec![Tok::Complex]);
        assert_eq!(kinds("-0.43e-4+0.912j"), vec![Tok::Minus, Tok::Complex]);
        assert_eq!(kinds("2j"), vec![Tok::Complex]);
        assert_eq!(kinds("1+x"), vec![Tok::Int, Tok::Plus, Tok::Ident]);
        assert_eq!(kinds("1+2"), vec![Tok::Int, Tok::Plus, Tok::Int]);
        assert_eq!(
            kinds("2*{a}-1"),
            vec![Tok::Int, Tok::Star, Tok::Free, Tok::Minus, Tok::Int]
        );
        assert_eq!(
            kinds("x**2 # c\n"),
            vec![Tok::Ident, Tok::StarStar, Tok::Int, Tok::Newline]
        );
        assert_eq!(kinds("\"a b\" $"), vec![Tok::Str, Tok::Error]);
    }
}
