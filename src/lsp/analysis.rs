//! One document's analysis for the language server: `cvc check` on the buffer's text (its
//! includes read from disk), and an index of every declaration and every use of a name, in
//! the root file and the files it includes, resolved with the language's scopes (loop
//! variables and a def's parameters and modes live in their body; the rest is global, in
//! statement order, an include's declarations taking effect where the include stands).

use crate::driver::{check_source, Checked, Options};
use crate::source::{FileId, Span};
use crate::syntax::ast::{DeclValue, Expr, ExprKind, File, LoopIter, OpArg, Stmt, StmtKind};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// What a name was declared as.
#[derive(Clone, Debug, PartialEq)]
pub enum SymbolKind {
    /// `TYPE NAME = ...` or `TYPE array NAME = ...`.
    Decl,
    Input,
    Param,
    Let,
    Output,
    Def,
    /// The variable of a `for` loop.
    LoopVar,
    /// A parameter name of a `def`.
    DefParam,
    /// A mode name of a `def`.
    DefMode,
}

impl SymbolKind {
    pub fn describe(&self) -> &'static str {
        match self {
            SymbolKind::Decl => "constant",
            SymbolKind::Input => "input",
            SymbolKind::Param => "trainable parameter",
            SymbolKind::Let => "let",
            SymbolKind::Output => "output",
            SymbolKind::Def => "def",
            SymbolKind::LoopVar => "loop variable",
            SymbolKind::DefParam => "def parameter",
            SymbolKind::DefMode => "def mode",
        }
    }
}

/// One declaration.
#[derive(Clone, Debug)]
pub struct Symbol {
    pub name: String,
    pub kind: SymbolKind,
    /// The name where it is declared.
    pub span: Span,
    /// The whole declaring statement (a loop or def: its header line).
    pub stmt_span: Span,
}

/// A gate operation's name or keyword argument, for hover.
#[derive(Clone, Debug)]
pub struct GateUse {
    pub span: Span,
    pub gate: String,
    /// `Some(kw)` for a keyword argument `kw=...`.
    pub keyword: Option<String>,
}

/// A trainable parameter element written with constant indices (`th[2, 3]`), for hints.
#[derive(Clone, Debug)]
pub struct ParamElement {
    pub symbol: usize,
    /// The index expression's end.
    pub end: Span,
    pub indices: Vec<i64>,
}

/// Everything the server answers from, for one version of one document.
pub struct Analysis {
    pub checked: Checked,
    pub root: FileId,
    /// Each loaded file's syntax tree (the root's from the buffer), as `cvc check` parsed it.
    pub asts: HashMap<FileId, File>,
    pub symbols: Vec<Symbol>,
    /// Uses of names: (where, which symbol).
    pub refs: Vec<(Span, usize)>,
    pub gate_uses: Vec<GateUse>,
    pub param_elements: Vec<ParamElement>,
    /// For each included file, the root file's `include` line that brings it in.
    pub included_by: HashMap<FileId, Span>,
}

impl Analysis {
    /// Checks `text` as the file at `path` and indexes it.
    pub fn new(path: &Path, text: &str, opts: &Options) -> Analysis {
        let name = path.display().to_string();
        let mut checked = check_source(&name, text, opts);
        let root = FileId(0);
        let asts = std::mem::take(&mut checked.asts);
        let mut a = Analysis {
            checked,
            root,
            asts,
            symbols: Vec::new(),
            refs: Vec::new(),
            gate_uses: Vec::new(),
            param_elements: Vec::new(),
            included_by: HashMap::new(),
        };
        let mut scopes = vec![HashMap::new()];
        let mut seen = HashSet::from([root]);
        if let Some(file) = a.asts.get(&root).cloned() {
            a.walk_block(&file.stmts, root, &mut scopes, &mut seen, None);
        }
        a
    }

    /// The source path of a loaded file.
    pub fn path_of(&self, id: FileId) -> Option<PathBuf> {
        self.checked.sources.get(id).map(|f| PathBuf::from(&f.name))
    }

    /// The file an `include "rel"` in file `from` loads, if it was loaded.
    fn resolve_include(&self, from: FileId, rel: &str) -> Option<FileId> {
        let base = self.path_of(from)?;
        let dir = base.parent().map(Path::to_path_buf).unwrap_or_default();
        let want = dir.join(rel);
        let want_name = want.display().to_string();
        let canon = std::fs::canonicalize(&want).ok();
        self.checked.sources.files().find_map(|(id, f)| {
            let same = f.name == want_name
                || (canon.is_some() && std::fs::canonicalize(&f.name).ok() == canon);
            (same && id != from).then_some(id)
        })
    }

    fn declare(
        &mut self,
        scopes: &mut [HashMap<String, usize>],
        name: &crate::syntax::ast::Ident,
        kind: SymbolKind,
        stmt_span: Span,
    ) {
        self.symbols.push(Symbol {
            name: name.name.clone(),
            kind,
            span: name.span,
            stmt_span,
        });
        if let Some(top) = scopes.last_mut() {
            top.insert(name.name.clone(), self.symbols.len() - 1);
        }
    }

    fn lookup(scopes: &[HashMap<String, usize>], name: &str) -> Option<usize> {
        scopes.iter().rev().find_map(|s| s.get(name).copied())
    }

    fn walk_block(
        &mut self,
        stmts: &[Stmt],
        file: FileId,
        scopes: &mut Vec<HashMap<String, usize>>,
        seen: &mut HashSet<FileId>,
        root_include: Option<Span>,
    ) {
        for s in stmts {
            self.walk_stmt(s, file, scopes, seen, root_include);
        }
    }

    fn walk_stmt(
        &mut self,
        s: &Stmt,
        file: FileId,
        scopes: &mut Vec<HashMap<String, usize>>,
        seen: &mut HashSet<FileId>,
        root_include: Option<Span>,
    ) {
        match &s.kind {
            StmtKind::Name(_) | StmtKind::Version(..) => {}
            StmtKind::Target(_, opts) | StmtKind::Type(_, opts) => {
                for (_, e) in opts {
                    self.walk_expr(e, scopes);
                }
            }
            StmtKind::Include(rel, sp) => {
                if let Some(id) = self.resolve_include(file, rel) {
                    let via = root_include.unwrap_or(*sp);
                    self.included_by.entry(id).or_insert(via);
                    if seen.insert(id) {
                        if let Some(ast) = self.asts.get(&id).cloned() {
                            self.walk_block(&ast.stmts, id, scopes, seen, Some(via));
                        }
                    }
                }
            }
            StmtKind::Decl {
                name, shape, value, ..
            } => {
                for e in shape.iter().flatten() {
                    self.walk_expr(e, scopes);
                }
                match value {
                    DeclValue::Expr(e) => self.walk_expr(e, scopes),
                    DeclValue::Rows(rows) => {
                        for e in rows.iter().flat_map(|(r, _)| r) {
                            self.walk_expr(e, scopes);
                        }
                    }
                }
                self.declare(scopes, name, SymbolKind::Decl, s.span);
            }
            StmtKind::Op { name, args, modes } => {
                match Self::lookup(scopes, &name.name) {
                    Some(sym) if self.symbols[sym].kind == SymbolKind::Def => {
                        self.refs.push((name.span, sym))
                    }
                    _ => self.gate_uses.push(GateUse {
                        span: name.span,
                        gate: name.name.clone(),
                        keyword: None,
                    }),
                }
                for a in args.iter().flatten() {
                    match a {
                        OpArg::Positional(e) => self.walk_expr(e, scopes),
                        OpArg::Keyword(k, e) => {
                            self.gate_uses.push(GateUse {
                                span: k.span,
                                gate: name.name.clone(),
                                keyword: Some(k.name.clone()),
                            });
                            self.walk_expr(e, scopes);
                        }
                    }
                }
                for e in modes {
                    self.walk_expr(e, scopes);
                }
            }
            StmtKind::For {
                var, iter, body, ..
            } => {
                match iter {
                    LoopIter::Range(r) => {
                        self.walk_expr(&r.0, scopes);
                        self.walk_expr(&r.1, scopes);
                        if let Some(e) = &r.2 {
                            self.walk_expr(e, scopes);
                        }
                    }
                    LoopIter::List(v) => {
                        for e in v {
                            self.walk_expr(e, scopes);
                        }
                    }
                }
                scopes.push(HashMap::new());
                self.declare(scopes, var, SymbolKind::LoopVar, s.span);
                self.walk_block(body, file, scopes, seen, root_include);
                scopes.pop();
            }
            StmtKind::Input { name, shape } => {
                for e in shape {
                    self.walk_expr(e, scopes);
                }
                self.declare(scopes, name, SymbolKind::Input, s.span);
            }
            StmtKind::Param { name, shape, init } => {
                for e in shape.iter().chain(&init.args) {
                    self.walk_expr(e, scopes);
                }
                self.declare(scopes, name, SymbolKind::Param, s.span);
            }
            StmtKind::Let { name, value } => {
                self.walk_expr(value, scopes);
                self.declare(scopes, name, SymbolKind::Let, s.span);
            }
            StmtKind::Output { name, value } => {
                self.walk_expr(value, scopes);
                self.declare(scopes, name, SymbolKind::Output, s.span);
            }
            StmtKind::Def {
                name,
                params,
                modes,
                body,
            } => {
                // the def is visible in its own body (a recursive call is reported by lowering)
                self.declare(scopes, name, SymbolKind::Def, s.span);
                scopes.push(HashMap::new());
                for p in params {
                    self.declare(scopes, p, SymbolKind::DefParam, s.span);
                }
                for m in modes {
                    self.declare(scopes, m, SymbolKind::DefMode, s.span);
                }
                self.walk_block(body, file, scopes, seen, root_include);
                scopes.pop();
            }
        }
    }

    fn walk_expr(&mut self, e: &Expr, scopes: &[HashMap<String, usize>]) {
        match &e.kind {
            ExprKind::Name(n) => {
                if let Some(sym) = Self::lookup(scopes, n) {
                    self.refs.push((e.span, sym));
                }
            }
            ExprKind::Neg(a) | ExprKind::Pos(a) => self.walk_expr(a, scopes),
            ExprKind::Binary(_, a, b) => {
                self.walk_expr(a, scopes);
                self.walk_expr(b, scopes);
            }
            ExprKind::Call(_, args) | ExprKind::List(args) => {
                for a in args {
                    self.walk_expr(a, scopes);
                }
            }
            ExprKind::Index(base, ix) => {
                self.walk_expr(base, scopes);
                for a in ix {
                    self.walk_expr(a, scopes);
                }
                if let ExprKind::Name(n) = &base.kind {
                    let consts: Option<Vec<i64>> = ix
                        .iter()
                        .map(|i| match i.kind {
                            ExprKind::Int(v) => Some(v),
                            _ => None,
                        })
                        .collect();
                    if let (Some(sym), Some(indices)) = (Self::lookup(scopes, n), consts) {
                        if self.symbols[sym].kind == SymbolKind::Param {
                            self.param_elements.push(ParamElement {
                                symbol: sym,
                                end: e.span,
                                indices,
                            });
                        }
                    }
                }
            }
            _ => {}
        }
    }

    /// The symbol declared or used at a byte offset of a file.
    pub fn symbol_at(&self, file: FileId, offset: usize) -> Option<usize> {
        let inside = |sp: &Span| {
            sp.file == file && (sp.start as usize) <= offset && offset <= sp.end as usize
        };
        self.refs
            .iter()
            .find(|(sp, _)| inside(sp))
            .map(|(_, s)| *s)
            .or_else(|| self.symbols.iter().position(|s| inside(&s.span)))
    }

    /// The gate name or keyword argument at a byte offset of a file.
    pub fn gate_use_at(&self, file: FileId, offset: usize) -> Option<&GateUse> {
        self.gate_uses.iter().find(|g| {
            g.span.file == file
                && (g.span.start as usize) <= offset
                && offset <= g.span.end as usize
        })
    }

    /// Every use of a symbol (not its declaration).
    pub fn uses_of(&self, sym: usize) -> impl Iterator<Item = Span> + '_ {
        self.refs
            .iter()
            .filter(move |(_, s)| *s == sym)
            .map(|(sp, _)| *sp)
    }

    /// The flat index of each trainable parameter's first element and its element count, by
    /// symbol: the lowered program's layout when the file compiled, else the declarations'
    /// literal shapes (up to the first shape that is not one).
    pub fn param_layout(&self) -> HashMap<usize, (usize, Vec<usize>)> {
        let mut out = HashMap::new();
        let params: Vec<usize> = (0..self.symbols.len())
            .filter(|&i| self.symbols[i].kind == SymbolKind::Param)
            .collect();
        if let Some(p) = &self.checked.program {
            for (k, decl) in p.params.iter().enumerate() {
                if let Some(&sym) = params.iter().find(|&&s| self.symbols[s].name == decl.name) {
                    out.entry(sym)
                        .or_insert((p.param_offset(k), decl.shape.clone()));
                }
            }
            return out;
        }
        let mut offset = 0usize;
        for sym in params {
            let Some(shape) = self.literal_shape(sym) else {
                break;
            };
            let n = shape.iter().product::<usize>();
            out.insert(sym, (offset, shape));
            offset += n;
        }
        out
    }

    fn literal_shape(&self, sym: usize) -> Option<Vec<usize>> {
        let s = &self.symbols[sym];
        let ast = self.asts.get(&s.span.file)?;
        let stmt = find_stmt(&ast.stmts, s.stmt_span)?;
        let StmtKind::Param { shape, .. } = &stmt.kind else {
            return None;
        };
        shape
            .iter()
            .map(|e| match e.kind {
                ExprKind::Int(v) if v >= 0 => Some(v as usize),
                _ => None,
            })
            .collect()
    }
}

/// The statement with exactly this span, at any depth.
pub fn find_stmt(stmts: &[Stmt], span: Span) -> Option<&Stmt> {
    for s in stmts {
        if s.span == span {
            return Some(s);
        }
        if let StmtKind::For { body, .. } | StmtKind::Def { body, .. } = &s.kind {
            if let Some(f) = find_stmt(body, span) {
                return Some(f);
            }
        }
    }
    None
}
