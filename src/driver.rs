//! The front end's driver: loads a file and its includes into a `SourceMap`, parses, lowers,
//! runs the checks and lints; `cvc::check` / `cvc::compile` (re-exported from lib.rs).

use crate::diag::Diagnostic;
use crate::ir::lints::{memory_guard, program_lints};
use crate::ir::lower::{lower, LowerInput};
use crate::ir::Program;
use crate::sema::lints;
use crate::source::{FileId, SourceFile, SourceMap, Span};
use crate::syntax::ast::{File, StmtKind};
use crate::syntax::{parse, Dialect};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Options of one compilation.
#[derive(Clone, Debug)]
pub struct Options {
    /// `None`: picked from the file extension (`.xbb` -> Xbb, anything else -> Cv).
    pub dialect: Option<Dialect>,
    /// The memory guard: refuse a state over this many bytes (default 4 GiB).
    pub max_state_bytes: u64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            dialect: None,
            max_state_bytes: lints::DEFAULT_MAX_STATE_BYTES,
        }
    }
}

/// Everything `cvc check` knows after one run.
pub struct Checked {
    pub sources: SourceMap,
    pub dialect: Dialect,
    /// The lowered program, when there were no errors.
    pub program: Option<Program>,
    /// Errors and warnings, in source order.
    pub diagnostics: Vec<Diagnostic>,
    /// The root file's `target` line, where lints about the cutoff point.
    pub target_span: Option<Span>,
    /// The syntax tree of each loaded file (the language server indexes them).
    pub asts: HashMap<FileId, File>,
}

impl Checked {
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(|d| d.is_error())
    }

    pub fn has_warnings(&self) -> bool {
        self.diagnostics.iter().any(|d| !d.is_error())
    }

    /// The summary line for a clean file.
    pub fn summary(&self) -> Option<String> {
        let p = self.program.as_ref()?;
        let names = |v: Vec<String>| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.join(", ")
            }
        };
        let shape = |s: &[usize]| {
            if s.is_empty() {
                String::new()
            } else {
                format!(
                    "[{}]",
                    s.iter()
                        .map(|x| x.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
        };
        Some(format!(
            "{} mode{}, cutoff {}, {} ops after unrolling, {} trainable parameters, inputs: {}, outputs: {}",
            p.modes,
            if p.modes == 1 { "" } else { "s" },
            p.cutoff.map(|c| c.to_string()).unwrap_or_else(|| "none".into()),
            p.ops.len(),
            p.param_count(),
            names(p.inputs.iter().map(|i| format!("{}{}", i.name, shape(&i.shape))).collect()),
            names(p.outputs.iter().map(|o| format!("{}{}", o.name, shape(&o.shape))).collect()),
        ))
    }
}

/// The dialect a path's extension selects.
pub fn dialect_of(path: &Path) -> Dialect {
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("xbb") => Dialect::Xbb,
        _ => Dialect::Cv,
    }
}

/// Checks a file on disk (and its includes).
pub fn check(path: &Path, opts: &Options) -> Checked {
    let name = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => check_source_at(
            &name,
            &text,
            path.parent().map(Path::to_path_buf),
            dialect_of(path),
            opts,
        ),
        Err(e) => {
            let mut sources = SourceMap::new();
            sources.add(SourceFile::new(name.clone(), ""));
            Checked {
                sources,
                dialect: opts.dialect.unwrap_or(dialect_of(path)),
                program: None,
                diagnostics: vec![Diagnostic::error(
                    "E0001",
                    format!("cannot read `{name}`: {e}"),
                )],
                target_span: None,
                asts: HashMap::new(),
            }
        }
    }
}

/// Checks source text; includes resolve relative to the directory of `name`.
pub fn check_source(name: &str, text: &str, opts: &Options) -> Checked {
    let p = Path::new(name);
    check_source_at(
        name,
        text,
        p.parent().map(Path::to_path_buf),
        dialect_of(p),
        opts,
    )
}

/// Compiles a file to the IR, or returns its errors (warnings are dropped).
pub fn compile(path: &Path, opts: &Options) -> Result<Program, Vec<Diagnostic>> {
    let c = check(path, opts);
    match c.program {
        Some(p) => Ok(p),
        None => Err(c.diagnostics.into_iter().filter(|d| d.is_error()).collect()),
    }
}

struct Loader {
    sources: SourceMap,
    asts: HashMap<FileId, File>,
    includes: HashMap<Span, FileId>,
    diags: Vec<Diagnostic>,
    dialect: Dialect,
    by_path: HashMap<PathBuf, FileId>,
}

impl Loader {
    /// Parses a loaded file and, depth first, the files it includes. `stack` holds the
    /// canonical paths of the files being loaded (an include of one of them is a cycle).
    fn load(&mut self, id: FileId, dir: Option<PathBuf>, stack: &mut Vec<PathBuf>) {
        let text = self
            .sources
            .get(id)
            .map(|f| f.text.clone())
            .unwrap_or_default();
        let (file, diags) = parse(id, &text, self.dialect);
        self.diags.extend(diags);
        let incs: Vec<(String, Span)> = file
            .stmts
            .iter()
            .filter_map(|s| match &s.kind {
                StmtKind::Include(p, sp) => Some((p.clone(), *sp)),
                _ => None,
            })
            .collect();
        self.asts.insert(id, file);
        for (rel, sp) in incs {
            let path = match &dir {
                Some(d) => d.join(&rel),
                None => PathBuf::from(&rel),
            };
            let canon = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
            if stack.contains(&canon) {
                self.diags.push(
                    Diagnostic::error("E0304", format!("including `{rel}` makes a cycle"))
                        .with_primary(sp, "this file is already being included")
                        .with_note(
                            "a file may not include itself, directly or through other files",
                        ),
                );
                continue;
            }
            if let Some(&fid) = self.by_path.get(&canon) {
                self.includes.insert(sp, fid);
                continue;
            }
            match std::fs::read_to_string(&path) {
                Ok(text) => {
                    let fid = self
                        .sources
                        .add(SourceFile::new(path.display().to_string(), text));
                    self.by_path.insert(canon.clone(), fid);
                    self.includes.insert(sp, fid);
                    stack.push(canon);
                    self.load(fid, path.parent().map(Path::to_path_buf), stack);
                    stack.pop();
                }
                Err(e) => self.diags.push(
                    Diagnostic::error("E0303", format!("cannot read included file `{rel}`: {e}"))
                        .with_primary(sp, format!("looked for `{}`", path.display()))
                        .with_note("include paths are relative to the including file"),
                ),
            }
        }
    }
}

fn check_source_at(
    name: &str,
    text: &str,
    dir: Option<PathBuf>,
    ext_dialect: Dialect,
    opts: &Options,
) -> Checked {
    let dialect = opts.dialect.unwrap_or(ext_dialect);
    let mut l = Loader {
        sources: SourceMap::new(),
        asts: HashMap::new(),
        includes: HashMap::new(),
        diags: Vec::new(),
        dialect,
        by_path: HashMap::new(),
    };
    let root = l.sources.add(SourceFile::new(name, text));
    let root_path = dir
        .as_ref()
        .map(|d| d.join(Path::new(name).file_name().unwrap_or_default()));
    let mut stack = Vec::new();
    if let Some(rp) = root_path {
        let canon = std::fs::canonicalize(&rp).unwrap_or(rp);
        l.by_path.insert(canon.clone(), root);
        stack.push(canon);
    }
    l.load(root, dir, &mut stack);
    let mut diags = std::mem::take(&mut l.diags);
    let syntax_errors = diags.iter().any(|d| d.is_error());
    let low = lower(&LowerInput {
        root,
        sources: &l.sources,
        asts: &l.asts,
        includes: &l.includes,
        dialect,
    });
    diags.extend(low.diagnostics);
    for (fid, file) in &l.asts {
        if let Some(src) = l.sources.get(*fid) {
            diags.extend(lints::ast_lints(file, src, dialect));
        }
    }
    let root_ast = l.asts.get(&root);
    let header_span = |want: &str| {
        root_ast.and_then(|f| {
            f.stmts.iter().find_map(|s| match (&s.kind, want) {
                (StmtKind::Target(..), "target")
                | (StmtKind::Type(..), "type")
                | (StmtKind::Name(..), "name") => Some(s.span),
                _ => None,
            })
        })
    };
    let first_span = root_ast
        .and_then(|f| f.stmts.first().map(|s| s.span))
        .unwrap_or(Span::new(root, 0, 0));
    let target_span = header_span("target");
    let errors = syntax_errors || low.has_errors;
    if !errors {
        let tspan = header_span("target").unwrap_or(first_span);
        if let Some(d) = memory_guard(&low.program, opts.max_state_bytes, tspan) {
            diags.push(d);
        }
        let type_span = header_span("type").unwrap_or(first_span);
        diags.extend(program_lints(&low.program, &low.unused, type_span));
        if dialect == Dialect::Xbb {
            diags.extend(crate::ir::portability::sf_lints(&low.program));
        }
        if low.program.name.is_empty() {
            diags.push(
                Diagnostic::warning("W0010", "the program has no `name` line")
                    .with_primary(Span::new(root, 0, 0), "expected `name NAME` first")
                    .with_note("Blackbird requires `name` and `version` header lines"),
            );
        } else if low.program.version.is_empty() {
            let sp = header_span("name").unwrap_or(first_span);
            diags.push(
                Diagnostic::warning("W0010", "the program has no `version` line")
                    .with_primary(sp, "expected `version 1.0` after this")
                    .with_note("Blackbird requires `name` and `version` header lines"),
            );
        }
    }
    diags.sort_by_key(|d| {
        let s = d.primary_span().unwrap_or_default();
        (s.file, s.start, s.end)
    });
    let has_errors = diags.iter().any(|d| d.is_error());
    Checked {
        sources: l.sources,
        dialect,
        program: (!has_errors).then_some(low.program),
        diagnostics: diags,
        target_span,
        asts: l.asts,
    }
}
