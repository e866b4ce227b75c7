//! The answers of the language server, computed from one [`Analysis`]: diagnostics, hover,
//! definition and references, completion, document symbols and inlay hints. Positions are
//! converted by the caller's [`Doc`]; nothing here knows about the connection.

use super::analysis::{find_stmt, Analysis, Symbol, SymbolKind};
use super::text::{path_to_uri, Encoding, LineIndex};
use crate::diag::Severity;
use crate::sema::{gate_docs, gates};
use crate::source::{FileId, Span};
use crate::syntax::ast::{Stmt, StmtKind};
use crate::syntax::token::{lex, Tok};
use lsp_types as lt;
use std::str::FromStr;

/// The functions of expressions (Blackbird's and the `.cv` extras) with their signatures.
const FUNCTIONS: &[(&str, &str)] = &[
    ("sqrt", "sqrt(x)"),
    ("exp", "exp(x)"),
    ("log", "log(x)"),
    ("sin", "sin(x)"),
    ("cos", "cos(x)"),
    ("tan", "tan(x)"),
    ("arcsin", "arcsin(x)"),
    ("arccos", "arccos(x)"),
    ("arctan", "arctan(x)"),
    ("sinh", "sinh(x)"),
    ("cosh", "cosh(x)"),
    ("tanh", "tanh(x)"),
    ("arcsinh", "arcsinh(x)"),
    ("arccosh", "arccosh(x)"),
    ("arctanh", "arctanh(x)"),
    ("atan", "atan(x), alias of arctan"),
    ("atan2", "atan2(y, x)"),
    ("abs", "abs(x)"),
    ("sign", "sign(x)"),
    ("pow", "pow(x, y)"),
    ("min", "min(a, b)"),
    ("max", "max(a, b)"),
    ("clip", "clip(x, lo, hi)"),
    (
        "mean",
        "mean(O): expectation value of an observable (outputs only)",
    ),
    ("var", "var(O): variance of an observable (outputs only)"),
    (
        "norm",
        "norm(): squared norm of the truncated state (outputs only)",
    ),
    ("X", "X(m): x quadrature of mode m"),
    ("P", "P(m): p quadrature of mode m"),
    ("Quad", "Quad(m, phi): X cos(phi) + P sin(phi)"),
    ("N", "N(m): photon number of mode m"),
];

/// Words that start statements.
const KEYWORDS: &[&str] = &[
    "name", "version", "target", "type", "include", "for", "def", "input", "param", "let",
    "output", "int", "float", "complex", "str", "bool",
];

/// A document's text with its line index and the client's position encoding.
pub struct Doc<'a> {
    pub text: &'a str,
    pub lines: &'a LineIndex,
    pub enc: Encoding,
}

impl Doc<'_> {
    pub fn range(&self, sp: Span) -> lt::Range {
        self.lines
            .range(self.text, sp.start as usize, sp.end as usize, self.enc)
    }
}

/// The range of a span in any loaded file (the root through `doc`, includes from their text).
fn range_in(a: &Analysis, doc: &Doc, sp: Span) -> lt::Range {
    if sp.file == a.root {
        return doc.range(sp);
    }
    match a.checked.sources.get(sp.file) {
        Some(f) => {
            LineIndex::new(&f.text).range(&f.text, sp.start as usize, sp.end as usize, doc.enc)
        }
        None => lt::Range::default(),
    }
}

fn location(a: &Analysis, doc: &Doc, root_uri: &lt::Uri, sp: Span) -> Option<lt::Location> {
    let uri = if sp.file == a.root {
        root_uri.clone()
    } else {
        path_to_uri(&a.path_of(sp.file)?)?
    };
    Some(lt::Location::new(uri, range_in(a, doc, sp)))
}

/// `cvc check`'s diagnostics as the protocol's, for the root document. A problem inside an
/// included file is shown on the root's `include` line that brings it in, with its own
/// location as related information. `docs_url` is the address of `docs/diagnostics.md`.
pub fn diagnostics(
    a: &Analysis,
    doc: &Doc,
    root_uri: &lt::Uri,
    docs_url: &str,
) -> Vec<lt::Diagnostic> {
    let mut out = Vec::new();
    for d in &a.checked.diagnostics {
        let primary = d.primary_span();
        let (range, prefix) = match primary {
            Some(sp) if sp.file == a.root => (doc.range(sp), String::new()),
            Some(sp) => {
                let Some(&via) = a.included_by.get(&sp.file) else {
                    continue;
                };
                let (line, col) = a
                    .checked
                    .sources
                    .get(sp.file)
                    .map(|f| f.line_col(sp.start as usize))
                    .unwrap_or((1, 1));
                let name = a
                    .checked
                    .sources
                    .get(sp.file)
                    .map(|f| f.name.clone())
                    .unwrap_or_default();
                (doc.range(via), format!("in {name}:{line}:{col}: "))
            }
            None => (lt::Range::default(), String::new()),
        };
        let mut message = format!("{prefix}{}", d.message);
        for n in &d.notes {
            message.push_str(&format!("\nnote: {n}"));
        }
        if let Some(h) = &d.help {
            message.push_str(&format!("\nhelp: {h}"));
        }
        let related: Vec<lt::DiagnosticRelatedInformation> = d
            .labels
            .iter()
            .filter_map(|l| {
                Some(lt::DiagnosticRelatedInformation {
                    location: location(a, doc, root_uri, l.span)?,
                    message: l.message.clone(),
                })
            })
            .collect();
        out.push(lt::Diagnostic {
            range,
            severity: Some(match d.severity {
                Severity::Error => lt::DiagnosticSeverity::ERROR,
                Severity::Warning => lt::DiagnosticSeverity::WARNING,
            }),
            code: Some(lt::NumberOrString::String(d.code.to_string())),
            code_description: lt::Uri::from_str(&format!(
                "{docs_url}#{}",
                d.code.to_ascii_lowercase()
            ))
            .ok()
            .map(|href| lt::CodeDescription { href }),
            source: Some("cvc".into()),
            message,
            related_information: (!related.is_empty()).then_some(related),
            tags: None,
            data: None,
        });
    }
    out
}

/// The signature line of a gate: `Sgate(r, phi=0) | 1 mode`.
pub fn gate_signature(spec: &gates::GateSpec) -> String {
    let modes = match spec.modes {
        gates::ModeCount::Exactly(1) => "1 mode".to_string(),
        gates::ModeCount::Exactly(n) => format!("{n} modes"),
        gates::ModeCount::AtLeast(n) => format!("{n}+ modes"),
    };
    format!("{} | {modes}", crate::ir::print::gate_call_text(spec))
}

/// Markdown for a gate: signature, convention, parameters, where it runs.
pub fn gate_markdown(name: &str, keyword: Option<&str>) -> Option<String> {
    let spec = gates::lookup(name)?;
    let mut s = format!("```cv\n{}\n```\n", gate_signature(spec));
    if spec.name != name {
        s.push_str(&format!("`{name}` is an alias of `{}`.\n\n", spec.name));
    }
    if let Some(d) = gate_docs::doc(name) {
        s.push_str(&format!("{}\n\n", d.convention));
    }
    for p in spec.params {
        let meaning = gate_docs::param_meaning(spec, p.name).unwrap_or("");
        let bold = keyword == Some(p.name);
        let n = if bold {
            format!("**`{}`**", p.name)
        } else {
            format!("`{}`", p.name)
        };
        s.push_str(&format!("- {n} ({}): {meaning}\n", kind_word(p.kind)));
    }
    let b = spec.backends;
    let backends: Vec<&str> = [
        (b.fock, "fock"),
        (b.gaussian, "gaussian"),
        (b.bosonic, "bosonic"),
        (b.tf, "tf"),
    ]
    .iter()
    .filter(|(on, _)| *on)
    .map(|(_, n)| *n)
    .collect();
    s.push_str(&format!(
        "\n{:?}; Strawberry Fields backends: {}; {}",
        spec.kind,
        if backends.is_empty() {
            "none".to_string()
        } else {
            backends.join(", ")
        },
        match (spec.simulated, spec.differentiable) {
            (true, true) => "simulated and differentiated by cvc",
            (true, false) => "simulated by cvc",
            _ => "not simulated by cvc",
        }
    ));
    Some(s)
}

/// How a parameter's value type reads in a hover.
fn kind_word(k: gates::ParamKind) -> &'static str {
    match k {
        gates::ParamKind::Real => "real",
        gates::ParamKind::Complex => "complex",
        gates::ParamKind::Int => "integer",
        gates::ParamKind::Array => "array",
        gates::ParamKind::Bool => "bool",
        gates::ParamKind::Str => "string",
    }
}

/// The source text of a span (first `max_lines` lines).
fn snippet(a: &Analysis, sp: Span, max_lines: usize) -> String {
    let Some(f) = a.checked.sources.get(sp.file) else {
        return String::new();
    };
    let text = f.text.get(sp.range()).unwrap_or("");
    text.lines().take(max_lines).collect::<Vec<_>>().join("\n")
}

/// Markdown for a declared name: its declaration, what it is, and for params their flat indices.
pub fn symbol_markdown(a: &Analysis, sym: usize) -> String {
    let s: &Symbol = &a.symbols[sym];
    let mut decl = snippet(a, s.stmt_span, 1);
    // an array's rows follow its declaration line
    if let Some(stmt) = a
        .asts
        .get(&s.span.file)
        .and_then(|f| find_stmt(&f.stmts, s.stmt_span))
    {
        if let StmtKind::Decl {
            value: crate::syntax::ast::DeclValue::Rows(rows),
            ..
        } = &stmt.kind
        {
            for (_, sp) in rows.iter().take(6) {
                decl.push_str("\n    ");
                decl.push_str(&snippet(a, *sp, 1));
            }
        }
    }
    let mut md = format!("```cv\n{decl}\n```\n{}", s.kind.describe());
    if s.kind == SymbolKind::Param {
        if let Some((off, shape)) = a.param_layout().get(&sym) {
            let n: usize = shape.iter().product();
            md.push_str(&format!(
                ": flat indices {off}..{} ({n} value{})",
                off + n.max(1) - 1,
                if n == 1 { "" } else { "s" }
            ));
        }
    }
    if s.span.file != a.root {
        if let Some(p) = a.path_of(s.span.file) {
            md.push_str(&format!(", declared in `{}`", p.display()));
        }
    }
    md
}

pub fn hover(a: &Analysis, doc: &Doc, offset: usize) -> Option<lt::Hover> {
    let (value, span) = if let Some(sym) = a.symbol_at(a.root, offset) {
        let sp = a
            .refs
            .iter()
            .find(|(sp, s)| {
                *s == sym
                    && sp.file == a.root
                    && sp.start as usize <= offset
                    && offset <= sp.end as usize
            })
            .map(|(sp, _)| *sp)
            .unwrap_or(a.symbols[sym].span);
        (symbol_markdown(a, sym), sp)
    } else {
        let g = a.gate_use_at(a.root, offset)?;
        (gate_markdown(&g.gate, g.keyword.as_deref())?, g.span)
    };
    Some(lt::Hover {
        contents: lt::HoverContents::Markup(lt::MarkupContent {
            kind: lt::MarkupKind::Markdown,
            value,
        }),
        range: Some(doc.range(span)),
    })
}

pub fn definition(a: &Analysis, doc: &Doc, uri: &lt::Uri, offset: usize) -> Option<lt::Location> {
    let sym = a.symbol_at(a.root, offset)?;
    location(a, doc, uri, a.symbols[sym].span)
}

pub fn references(
    a: &Analysis,
    doc: &Doc,
    uri: &lt::Uri,
    offset: usize,
    include_declaration: bool,
) -> Vec<lt::Location> {
    let Some(sym) = a.symbol_at(a.root, offset) else {
        return Vec::new();
    };
    let decl = include_declaration.then_some(a.symbols[sym].span);
    decl.into_iter()
        .chain(a.uses_of(sym))
        .filter_map(|sp| location(a, doc, uri, sp))
        .collect()
}

/// Completion at a byte offset of the root: inside the parentheses of an operation its
/// keyword arguments first; at the start of a statement gate names, defs and keywords;
/// elsewhere declared names, functions and observables.
pub fn completion(a: &Analysis, doc: &Doc, offset: usize) -> Vec<lt::CompletionItem> {
    let line_start = doc.text[..offset.min(doc.text.len())]
        .rfind('\n')
        .map(|i| i + 1)
        .unwrap_or(0);
    let before = &doc.text[line_start..offset.min(doc.text.len())];
    let toks = lex(before);
    let typing_word = toks
        .last()
        .is_some_and(|t| t.tok == Tok::Ident && t.end == before.len());
    let settled = if typing_word {
        &toks[..toks.len() - 1]
    } else {
        &toks[..]
    };
    let mut items = Vec::new();
    // the operation whose argument list is open: `Name ( ...` with the `(` unclosed
    let mut depth = 0i32;
    let mut open_op = None;
    for (i, t) in settled.iter().enumerate() {
        match t.tok {
            Tok::LParen | Tok::LBracket => {
                depth += 1;
                if depth == 1 && t.tok == Tok::LParen && i == 1 {
                    open_op = Some(settled[0].text);
                }
            }
            Tok::RParen | Tok::RBracket => {
                depth -= 1;
                if depth == 0 {
                    open_op = None;
                }
            }
            _ => {}
        }
    }
    let at_statement_start = settled.is_empty();
    if let Some(spec) = open_op.and_then(gates::lookup) {
        for p in spec.params {
            items.push(lt::CompletionItem {
                label: format!("{}=", p.name),
                kind: Some(lt::CompletionItemKind::PROPERTY),
                detail: gate_docs::param_meaning(spec, p.name).map(str::to_string),
                insert_text: Some(format!("{}=", p.name)),
                sort_text: Some(format!("0{}", p.name)),
                ..Default::default()
            });
        }
    }
    if at_statement_start {
        for name in gates::all_names() {
            if let Some(spec) = gates::lookup(name) {
                items.push(lt::CompletionItem {
                    label: name.to_string(),
                    kind: Some(lt::CompletionItemKind::FUNCTION),
                    detail: Some(gate_signature(spec)),
                    documentation: gate_docs::doc(name)
                        .map(|d| lt::Documentation::String(d.convention.to_string())),
                    sort_text: Some(format!("1{name}")),
                    ..Default::default()
                });
            }
        }
        for k in KEYWORDS {
            items.push(lt::CompletionItem {
                label: k.to_string(),
                kind: Some(lt::CompletionItemKind::KEYWORD),
                sort_text: Some(format!("3{k}")),
                ..Default::default()
            });
        }
    } else {
        for (f, sig) in FUNCTIONS {
            items.push(lt::CompletionItem {
                label: f.to_string(),
                kind: Some(lt::CompletionItemKind::FUNCTION),
                detail: Some(sig.to_string()),
                sort_text: Some(format!("3{f}")),
                ..Default::default()
            });
        }
        for c in ["pi", "e", "True", "False"] {
            items.push(lt::CompletionItem {
                label: c.to_string(),
                kind: Some(lt::CompletionItemKind::CONSTANT),
                sort_text: Some(format!("4{c}")),
                ..Default::default()
            });
        }
    }
    // declared names visible somewhere before the cursor (defs only where a statement starts)
    let mut seen = std::collections::HashSet::new();
    for s in &a.symbols {
        let usable = match s.kind {
            SymbolKind::Def => at_statement_start,
            SymbolKind::Output => false,
            _ => !at_statement_start,
        };
        let visible = s.span.file != a.root || (s.span.start as usize) < offset;
        if usable && visible && seen.insert(s.name.clone()) {
            items.push(lt::CompletionItem {
                label: s.name.clone(),
                kind: Some(match s.kind {
                    SymbolKind::Def => lt::CompletionItemKind::FUNCTION,
                    SymbolKind::Decl => lt::CompletionItemKind::CONSTANT,
                    _ => lt::CompletionItemKind::VARIABLE,
                }),
                detail: Some(format!(
                    "{}: {}",
                    s.kind.describe(),
                    snippet(a, s.stmt_span, 1).trim()
                )),
                sort_text: Some(format!("2{}", s.name)),
                ..Default::default()
            });
        }
    }
    items
}

/// The outline of the root file: header, declarations, defs and loops (with their bodies).
pub fn document_symbols(a: &Analysis, doc: &Doc) -> Vec<lt::DocumentSymbol> {
    a.asts
        .get(&a.root)
        .map(|f| symbols_of(&f.stmts, doc))
        .unwrap_or_default()
}

#[allow(deprecated)] // `DocumentSymbol::deprecated` must be written out; it is None
fn symbols_of(stmts: &[Stmt], doc: &Doc) -> Vec<lt::DocumentSymbol> {
    let mut out = Vec::new();
    for s in stmts {
        let text = doc.text.get(s.span.range()).unwrap_or("");
        let first_line = text.lines().next().unwrap_or("").trim().to_string();
        let (name, kind, sel, children) = match &s.kind {
            StmtKind::Name(id) => (id.name.clone(), lt::SymbolKind::MODULE, id.span, vec![]),
            StmtKind::Decl { name, ty, .. } => (
                name.name.clone(),
                lt::SymbolKind::CONSTANT,
                name.span,
                vec![ty.as_str().to_string()],
            ),
            StmtKind::Input { name, .. } => (
                name.name.clone(),
                lt::SymbolKind::VARIABLE,
                name.span,
                vec!["input".into()],
            ),
            StmtKind::Param { name, .. } => (
                name.name.clone(),
                lt::SymbolKind::ARRAY,
                name.span,
                vec!["param".into()],
            ),
            StmtKind::Let { name, .. } => (
                name.name.clone(),
                lt::SymbolKind::VARIABLE,
                name.span,
                vec!["let".into()],
            ),
            StmtKind::Output { name, .. } => (
                name.name.clone(),
                lt::SymbolKind::EVENT,
                name.span,
                vec!["output".into()],
            ),
            StmtKind::Def { name, body, .. } => {
                let kids = symbols_of(body, doc);
                out.push(lt::DocumentSymbol {
                    name: name.name.clone(),
                    detail: Some(first_line),
                    kind: lt::SymbolKind::FUNCTION,
                    tags: None,
                    deprecated: None,
                    range: doc.range(body_span(s, body)),
                    selection_range: doc.range(name.span),
                    children: Some(kids),
                });
                continue;
            }
            StmtKind::For { var, body, .. } => {
                let kids = symbols_of(body, doc);
                out.push(lt::DocumentSymbol {
                    name: first_line.clone(),
                    detail: None,
                    kind: lt::SymbolKind::NAMESPACE,
                    tags: None,
                    deprecated: None,
                    range: doc.range(body_span(s, body)),
                    selection_range: doc.range(var.span),
                    children: Some(kids),
                });
                continue;
            }
            _ => continue,
        };
        out.push(lt::DocumentSymbol {
            name,
            detail: children.first().cloned().or(Some(first_line)),
            kind,
            tags: None,
            deprecated: None,
            range: doc.range(s.span),
            selection_range: doc.range(sel),
            children: None,
        });
    }
    out
}

/// A block statement's header joined with its last body statement.
fn body_span(s: &Stmt, body: &[Stmt]) -> Span {
    body.iter()
        .map(|b| match &b.kind {
            StmtKind::For { body: bb, .. } | StmtKind::Def { body: bb, .. } => body_span(b, bb),
            _ => b.span,
        })
        .fold(s.span, Span::join)
}

/// Inlay hints in `range` of the root: after each `param` declaration its flat indices, and
/// after each element written with constant indices (`th[2, 3]`) its flat index.
pub fn inlay_hints(a: &Analysis, doc: &Doc, range: lt::Range) -> Vec<lt::InlayHint> {
    let layout = a.param_layout();
    let lo = doc.lines.offset(doc.text, range.start, doc.enc);
    let hi = doc.lines.offset(doc.text, range.end, doc.enc);
    let mut out = Vec::new();
    let in_range = |sp: Span| sp.file == a.root && sp.end as usize >= lo && sp.start as usize <= hi;
    for (sym, s) in a.symbols.iter().enumerate() {
        if s.kind != SymbolKind::Param || !in_range(s.stmt_span) {
            continue;
        }
        let Some((off, shape)) = layout.get(&sym) else {
            continue;
        };
        let n: usize = shape.iter().product();
        // after the name and shape, before `~`
        let stmt_text = doc.text.get(s.stmt_span.range()).unwrap_or("");
        let before_tilde = stmt_text.find('~').map(|i| stmt_text[..i].trim_end().len());
        let at = s.stmt_span.start as usize + before_tilde.unwrap_or(stmt_text.len());
        let label = if n == 1 {
            format!("#{off}")
        } else {
            format!("#{off}..#{}", off + n.max(1) - 1)
        };
        out.push(hint(doc, at, label, "flat indices in the parameter vector"));
    }
    for el in &a.param_elements {
        if !in_range(el.end) {
            continue;
        }
        let Some((off, shape)) = layout.get(&el.symbol) else {
            continue;
        };
        if el.indices.len() != shape.len() && !(shape.is_empty() && el.indices.len() == 1) {
            continue;
        }
        // row-major: the flat index is sum_k i_k * prod_{l>k} shape_l
        let mut flat = 0usize;
        let mut ok = true;
        for (k, &i) in el.indices.iter().enumerate() {
            let dim = shape.get(k).copied().unwrap_or(1);
            if i < 0 || i as usize >= dim {
                ok = false;
                break;
            }
            flat = flat * dim + i as usize;
        }
        if ok {
            out.push(hint(
                doc,
                el.end.end as usize,
                format!("#{}", off + flat),
                "flat index in the parameter vector",
            ));
        }
    }
    out.sort_by_key(|h| (h.position.line, h.position.character));
    out
}

fn hint(doc: &Doc, at: usize, label: String, tooltip: &str) -> lt::InlayHint {
    lt::InlayHint {
        position: doc.lines.position(doc.text, at, doc.enc),
        label: lt::InlayHintLabel::String(label),
        kind: Some(lt::InlayHintKind::TYPE),
        text_edits: None,
        tooltip: Some(lt::InlayHintTooltip::String(tooltip.to_string())),
        padding_left: Some(true),
        padding_right: Some(false),
        data: None,
    }
}

/// The whole-document edit that formats it, or none when it is formatted or does not parse.
pub fn formatting(doc: &Doc, dialect: crate::syntax::Dialect) -> Option<Vec<lt::TextEdit>> {
    let formatted = crate::syntax::format::format_source(FileId(0), doc.text, dialect).ok()?;
    if formatted == doc.text {
        return Some(Vec::new());
    }
    Some(vec![lt::TextEdit {
        range: doc.lines.range(doc.text, 0, doc.text.len(), doc.enc),
        new_text: formatted,
    }])
}
