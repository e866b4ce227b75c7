//! The expression grammar (chumsky combinators): literals, names, calls, indexing, arrays
//! and the operator precedence of each dialect, and the token helpers the statement parser
//! shares.

use super::*;

/// Expressions as chumsky builds them: spans are token-index ranges, converted to byte spans
/// afterwards by [`P::fix_expr`].
pub(super) type RawExpr = Expr;

pub(super) fn tok<'a, 's: 'a>(k: Tok) -> impl Parser<'a, In<'a, 's>, T<'s>, Err<'a, 's>> + Clone {
    any().filter(move |t: &T| t.tok == k).labelled(k.describe())
}

pub(super) fn kw<'a, 's: 'a>(
    word: &'static str,
) -> impl Parser<'a, In<'a, 's>, T<'s>, Err<'a, 's>> + Clone {
    any()
        .filter(move |t: &T| t.tok == Tok::Ident && t.text == word)
        .labelled(word)
}

pub(super) fn ispan(s: SimpleSpan) -> Span {
    // token-index span, fixed up later
    Span::new(FileId(u32::MAX), s.start, s.end)
}

pub(super) fn ident<'a, 's: 'a>() -> impl Parser<'a, In<'a, 's>, Ident, Err<'a, 's>> + Clone {
    tok(Tok::Ident)
        .map_with(|t, e| Ident {
            name: t.text.to_string(),
            span: ispan(e.span()),
        })
        .labelled("a name")
}

pub(super) fn mk(kind: ExprKind, s: SimpleSpan) -> Expr {
    Expr {
        kind,
        span: ispan(s),
    }
}

pub(super) fn parse_complex(text: &str) -> Option<(f64, f64, bool)> {
    let body = text.strip_suffix(['j', 'J'])?;
    // the split point is a sign not directly after an exponent marker and not at the start
    let bytes = body.as_bytes();
    let mut split = None;
    for i in (1..bytes.len()).rev() {
        if (bytes[i] == b'+' || bytes[i] == b'-') && !matches!(bytes[i - 1], b'e' | b'E') {
            split = Some(i);
            break;
        }
    }
    match split {
        Some(i) => {
            let re: f64 = body[..i].parse().ok()?;
            let im: f64 = body[i..].parse().ok()?;
            Some((re, im, true))
        }
        None => Some((0.0, body.parse().ok()?, false)),
    }
}

pub(super) fn expr_parser<'a, 's: 'a>(
    dialect: Dialect,
) -> impl Parser<'a, In<'a, 's>, RawExpr, Err<'a, 's>> + Clone {
    use chumsky::pratt::*;
    recursive(move |expr| {
        let list = expr
            .clone()
            .separated_by(tok(Tok::Comma))
            .allow_trailing()
            .collect::<Vec<_>>();
        let literal = any()
            .filter(|t: &T| {
                matches!(
                    t.tok,
                    Tok::Int | Tok::Float | Tok::Complex | Tok::Str | Tok::Free
                )
            })
            .try_map(|t: T, span| {
                let bad = || Rich::custom(span, format!("`{}` is not a valid number", t.text));
                let kind = match t.tok {
                    // an integer beyond i64 reads as a float (Python would keep it exact)
                    Tok::Int => match t.text.parse::<i64>() {
                        Ok(v) => ExprKind::Int(v),
                        Err(_) => ExprKind::Float(t.text.parse().map_err(|_| bad())?),
                    },
                    Tok::Float => ExprKind::Float(t.text.parse().map_err(|_| bad())?),
                    Tok::Complex => {
                        let (re, im, pair) = parse_complex(t.text).ok_or_else(bad)?;
                        ExprKind::Complex { re, im, pair }
                    }
                    Tok::Str => ExprKind::Str(t.text[1..t.text.len() - 1].to_string()),
                    Tok::Free => ExprKind::Free(t.text[1..t.text.len() - 1].trim().to_string()),
                    _ => {
                        return Err(Rich::custom(
                            span,
                            format!("expected a value, found `{}`", t.text),
                        ))
                    }
                };
                Ok(kind)
            })
            .map_with(|k, e| mk(k, e.span()))
            .labelled("a value");
        let name_or_call = ident()
            .then(
                list.clone()
                    .delimited_by(tok(Tok::LParen), tok(Tok::RParen))
                    .or_not(),
            )
            .map_with(|(id, args), e| match args {
                Some(args) => mk(ExprKind::Call(id, args), e.span()),
                None => {
                    let kind = match id.name.as_str() {
                        "True" => ExprKind::Bool(true),
                        "False" => ExprKind::Bool(false),
                        _ => ExprKind::Name(id.name),
                    };
                    mk(kind, e.span())
                }
            });
        let paren = expr
            .clone()
            .delimited_by(tok(Tok::LParen), tok(Tok::RParen));
        let list_lit = list
            .clone()
            .delimited_by(tok(Tok::LBracket), tok(Tok::RBracket))
            .map_with(|items, e| mk(ExprKind::List(items), e.span()));
        let atom = choice((literal, name_or_call, paren, list_lit));
        // postfix indexing A[k] / A[i, j]
        let index = expr
            .clone()
            .separated_by(tok(Tok::Comma))
            .at_least(1)
            .collect::<Vec<_>>()
            .delimited_by(tok(Tok::LBracket), tok(Tok::RBracket))
            .map_with(|ix, e| (ix, e.span()));
        let indexed = atom.foldl(
            index.repeated(),
            |base: Expr, (ix, s): (Vec<Expr>, SimpleSpan)| {
                let span = Span::new(FileId(u32::MAX), base.span.start as usize, s.end);
                Expr {
                    kind: ExprKind::Index(Box::new(base), ix),
                    span,
                }
            },
        );
        let neg_power = match dialect {
            // Blackbird: unary minus binds tighter than `**`
            Dialect::Xbb => 5,
            // Python: `-x**2` is `-(x**2)`
            Dialect::Cv => 3,
        };
        let bin = |op: BinOp| {
            move |l: Expr,
                  _,
                  r: Expr,
                  e: &mut chumsky::input::MapExtra<'a, '_, In<'a, 's>, Err<'a, 's>>| {
                mk(ExprKind::Binary(op, Box::new(l), Box::new(r)), e.span())
            }
        };
        indexed
            .pratt((
                prefix(neg_power, tok(Tok::Minus), |_, rhs: Expr, e| {
                    let s = e.span();
                    match rhs.kind {
                        ExprKind::Complex { re, im, pair: true } => mk(
                            ExprKind::Complex {
                                re: -re,
                                im,
                                pair: true,
                            },
                            s,
                        ),
                        _ => mk(ExprKind::Neg(Box::new(rhs)), s),
                    }
                }),
                prefix(neg_power, tok(Tok::Plus), |_, rhs: Expr, e| {
                    mk(ExprKind::Pos(Box::new(rhs)), e.span())
                }),
                infix(right(4), tok(Tok::StarStar), bin(BinOp::Pow)),
                infix(left(2), tok(Tok::Star), bin(BinOp::Mul)),
                infix(left(2), tok(Tok::Slash), bin(BinOp::Div)),
                infix(left(1), tok(Tok::Plus), bin(BinOp::Add)),
                infix(left(1), tok(Tok::Minus), bin(BinOp::Sub)),
            ))
            .labelled("an expression")
    })
}

pub(super) fn shape_parser<'a, 's: 'a>(
    d: Dialect,
) -> impl Parser<'a, In<'a, 's>, Vec<Expr>, Err<'a, 's>> + Clone {
    expr_parser(d)
        .separated_by(tok(Tok::Comma))
        .allow_trailing()
        .collect::<Vec<_>>()
        .delimited_by(tok(Tok::LBracket), tok(Tok::RBracket))
}
