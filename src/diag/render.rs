//! Rendering diagnostics (the only ariadne user): rustc-style reports for people, one JSON
//! object per line for editors and CI.

use super::{Diagnostic, Severity};
use crate::source::SourceMap;
use ariadne::{Cache, Color, Config, IndexType, Label, Report, ReportKind};
use std::fmt::Write as _;

/// Whether to colour output: only on a terminal, and never when `NO_COLOR` is set to a
/// non-empty value (<https://no-color.org>).
pub fn use_color(is_terminal: bool) -> bool {
    color_wanted(is_terminal, std::env::var_os("NO_COLOR").as_deref())
}

/// [`use_color`] with the environment passed in.
pub fn color_wanted(is_terminal: bool, no_color: Option<&std::ffi::OsStr>) -> bool {
    is_terminal && no_color.is_none_or(|v| v.is_empty())
}

/// Most diagnostics [`render_all`] draws; the rest are counted in one closing line.
pub const MAX_RENDERED: usize = 200;

/// ariadne's cache of every source text, keyed by file name.
fn source_cache(sources: &SourceMap) -> impl Cache<String> {
    ariadne::sources(
        sources
            .files()
            .map(|(_, f)| (f.name.clone(), f.text.clone()))
            .collect::<Vec<_>>(),
    )
}

/// Renders one diagnostic as ariadne draws it (labelled source lines, code, notes, help).
pub fn render(d: &Diagnostic, sources: &SourceMap, color: bool) -> String {
    render_with(d, sources, color, &mut source_cache(sources))
}

/// Renders the diagnostics of one compilation, at most `limit` of them, then one line
/// counting the rest. The source cache is built once for all (built per diagnostic, the
/// cost grew as the number of diagnostics times the length of the file).
pub fn render_all(
    diagnostics: &[Diagnostic],
    sources: &SourceMap,
    color: bool,
    limit: usize,
) -> String {
    let mut cache = source_cache(sources);
    let mut out = String::new();
    for d in diagnostics.iter().take(limit) {
        out.push_str(&render_with(d, sources, color, &mut cache));
    }
    if let Some(rest) = diagnostics.get(limit..).filter(|r| !r.is_empty()) {
        let errors = rest.iter().filter(|d| d.is_error()).count();
        let warnings = rest.len() - errors;
        let _ = writeln!(
            out,
            "... and {} more diagnostic{} not shown ({errors} error{}, {warnings} warning{}); `--format json` lists them all",
            rest.len(),
            if rest.len() == 1 { "" } else { "s" },
            if errors == 1 { "" } else { "s" },
            if warnings == 1 { "" } else { "s" },
        );
    }
    out
}

/// [`render`] with a source cache built by the caller.
fn render_with(
    d: &Diagnostic,
    sources: &SourceMap,
    color: bool,
    cache: impl Cache<String>,
) -> String {
    let kind = match d.severity {
        Severity::Error => ReportKind::Error,
        Severity::Warning => ReportKind::Warning,
    };
    let Some(primary) = d.primary_span() else {
        // no location: a one-line report
        let mut s = format!("{}[{}]: {}\n", sev_word(d.severity), d.code, d.message);
        for n in &d.notes {
            let _ = writeln!(s, "  = note: {n}");
        }
        if let Some(h) = &d.help {
            let _ = writeln!(s, "  = help: {h}");
        }
        return s;
    };
    let name = |id: crate::source::FileId| {
        sources
            .get(id)
            .map(|f| f.name.clone())
            .unwrap_or_else(|| "<unknown>".into())
    };
    let clamp = |sp: crate::source::Span| {
        let len = sources.get(sp.file).map(|f| f.text.len()).unwrap_or(0);
        let a = (sp.start as usize).min(len);
        let b = (sp.end as usize).min(len).max(a);
        a..b
    };
    let mut rep = Report::build(kind, (name(primary.file), clamp(primary)))
        .with_config(
            Config::default()
                .with_color(color)
                .with_index_type(IndexType::Byte),
        )
        .with_code(d.code)
        .with_message(&d.message);
    for l in &d.labels {
        let c = if l.primary {
            match d.severity {
                Severity::Error => Color::Red,
                Severity::Warning => Color::Yellow,
            }
        } else {
            Color::Blue
        };
        rep = rep.with_label(
            Label::new((name(l.span.file), clamp(l.span)))
                .with_message(&l.message)
                .with_color(c)
                .with_order(if l.primary { 0 } else { 1 }),
        );
    }
    for n in &d.notes {
        rep = rep.with_note(n);
    }
    if let Some(h) = &d.help {
        rep = rep.with_help(h);
    }
    let mut out = Vec::new();
    if rep.finish().write(cache, &mut out).is_err() {
        return format!("{}[{}]: {}\n", sev_word(d.severity), d.code, d.message);
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn sev_word(s: Severity) -> &'static str {
    match s {
        Severity::Error => "error",
        Severity::Warning => "warning",
    }
}

/// One diagnostic as a single-line JSON object: code, severity, message, file, line, column,
/// end {line, column} (1-based; column counts characters), plus help and notes.
pub fn render_json(d: &Diagnostic, sources: &SourceMap) -> String {
    let mut obj = serde_json::Map::new();
    obj.insert("code".into(), d.code.into());
    obj.insert("severity".into(), sev_word(d.severity).into());
    obj.insert("message".into(), d.message.clone().into());
    match d
        .primary_span()
        .and_then(|s| sources.get(s.file).map(|f| (s, f)))
    {
        Some((s, f)) => {
            let (l, c) = f.line_col(s.start as usize);
            let (el, ec) = f.line_col(s.end as usize);
            obj.insert("file".into(), f.name.clone().into());
            obj.insert("line".into(), l.into());
            obj.insert("column".into(), c.into());
            obj.insert("end".into(), serde_json::json!({"line": el, "column": ec}));
        }
        None => {
            obj.insert("file".into(), serde_json::Value::Null);
            obj.insert("line".into(), serde_json::Value::Null);
            obj.insert("column".into(), serde_json::Value::Null);
            obj.insert("end".into(), serde_json::Value::Null);
        }
    }
    if let Some(h) = &d.help {
        obj.insert("help".into(), h.clone().into());
    }
    if !d.notes.is_empty() {
        obj.insert("notes".into(), d.notes.clone().into());
    }
    serde_json::Value::Object(obj).to_string()
}
