//! Lowering: AST -> flat IR `Program`, by one walk that evaluates the program at compile time.
//!
//! Loops are unrolled, `def`s and includes expanded, lets inlined, constants folded; gate
//! arguments become numbers or real `Expr`s over inputs/params/free parameters/`qN`. The checks
//! that need values (names and scopes, types and shapes, indices in bounds, gate
//! arity/kwargs/modes against the gate table) happen during the walk, so they see each
//! unrolled iteration. The walker is `Lowerer`; each construct family has its own file, and
//! the sub-checkers borrow the walker:
//!
//! - `statements.rs`: the statement walk (headers, declarations, loops, outputs);
//! - `op_call.rs`: operation calls checked against the gate table (`op_call::OpCall`);
//! - `defs.rs`: `def` definitions and their expansion;
//! - `consteval.rs`: compile-time evaluation of expressions (`consteval::ConstEvaluator`)
//!   and the conversion of values to the IR's values and expressions;
//! - `observables.rs`: `mean(X(m))`, `var(...)`, `norm()` in outputs;
//! - `values.rs`: the compile-time values and what names are bound to.

mod consteval;
mod defs;
mod observables;
mod op_call;
mod statements;
mod values;

use super::expr::visit_leaves;
use super::program::*;
use crate::diag::Diagnostic;
use crate::source::{FileId, SourceMap, Span};
use crate::syntax::ast;
use crate::syntax::Dialect;
use std::collections::{HashMap, HashSet};
use values::{share, val_nodes, Bind, Val};

/// Most ops plus loop iterations one program may unroll to (a guard against runaway loops).
pub const MAX_UNROLLED: usize = 100_000;
/// Deepest nesting of loop bodies and `def` expansions together.
pub const MAX_NESTING: usize = 16;
/// Most expression terms all declarations of one program may hold together, each counting
/// its own terms once (the earlier lets it uses are shared nodes, not copies): a bound on
/// lowering's memory (about 40 bytes a term) that only arrays of millions of symbolic
/// elements reach, never a chain of lets.
pub const MAX_PROGRAM_NODES: usize = 2_000_000;

/// Everything lowering needs: parsed files and where each `include` resolved to.
pub struct LowerInput<'a> {
    pub root: FileId,
    pub sources: &'a SourceMap,
    pub asts: &'a HashMap<FileId, ast::File>,
    /// The file an `include "..."` statement (keyed by the string's span) resolved to.
    pub includes: &'a HashMap<Span, FileId>,
    pub dialect: Dialect,
}

/// The result of lowering: a program (if no error stopped it) and every diagnostic found.
pub struct Lowered {
    pub program: Program,
    pub diagnostics: Vec<Diagnostic>,
    /// True when an error means `program` is incomplete.
    pub has_errors: bool,
    /// Declarations of variables, inputs, params and lets never read (for the unused lint).
    pub unused: Vec<(String, Span, &'static str)>,
}

/// The lowering walker: the scopes of names, the program built so far, and the diagnostics.
struct Lowerer<'a> {
    input: &'a LowerInput<'a>,
    diagnostics: Vec<Diagnostic>,
    /// (code, primary span, message) of every diagnostic pushed: an unrolled loop reports
    /// the same mistake once, not once per iteration.
    reported: HashSet<(&'static str, Span, String)>,
    /// Innermost last; a `def` body sees only the outermost (top-level) scope and its own.
    scopes: Vec<HashMap<String, Bind>>,
    program: Program,
    /// The loop iterations and `def` expansions enclosing the statement being lowered.
    open_groups: Vec<Group>,
    next_group_id: usize,
    /// Ops plus loop iterations still allowed ([`MAX_UNROLLED`] at the start).
    unroll_budget: usize,
    /// Set by an error that stops the walk (budget spent, runaway recursion, huge value).
    aborted: bool,
    /// Expression terms held by the declarations so far (at most [`MAX_PROGRAM_NODES`]).
    held_nodes: usize,
    /// Declaration spans of the names read at least once.
    read_decls: HashSet<Span>,
    /// (name, declaration span, what it is) of every declaration, for the unused lint.
    declarations: Vec<(String, Span, &'static str)>,
    /// The spans of `declarations` (a loop body declares the same span once per iteration).
    declared_spans: HashSet<Span>,
    /// Names of the outputs declared so far (for E0202).
    output_names: HashSet<String>,
    /// True while lowering an `output`'s value: only there may observables appear.
    in_output: bool,
    /// Names of the defs being expanded (a repeat is recursion).
    expanding_defs: Vec<String>,
    include_stack: Vec<FileId>,
    /// Modes measured and not prepared again since (for W0005).
    measured_modes: HashSet<usize>,
    has_errors: bool,
    /// Set by the first operation: header lines after it are out of place (E0107).
    body_started: bool,
}

/// Lowers the root file (and what it includes) to a `Program`.
pub fn lower(input: &LowerInput) -> Lowered {
    let mut walker = Lowerer {
        input,
        diagnostics: Vec::new(),
        reported: HashSet::new(),
        scopes: vec![HashMap::new()],
        program: Program {
            name: String::new(),
            version: String::new(),
            target: None,
            program_type: None,
            modes: 0,
            cutoff: None,
            inputs: Vec::new(),
            params: Vec::new(),
            free_params: Vec::new(),
            outputs: Vec::new(),
            ops: Vec::new(),
        },
        open_groups: Vec::new(),
        next_group_id: 0,
        unroll_budget: MAX_UNROLLED,
        aborted: false,
        held_nodes: 0,
        read_decls: HashSet::new(),
        declarations: Vec::new(),
        declared_spans: HashSet::new(),
        output_names: HashSet::new(),
        in_output: false,
        expanding_defs: Vec::new(),
        include_stack: vec![input.root],
        measured_modes: HashSet::new(),
        has_errors: false,
        body_started: false,
    };
    if let Some(file) = input.asts.get(&input.root) {
        walker.statements(&file.stmts, true);
    }
    walker.count_modes();
    let unused = walker
        .declarations
        .iter()
        .filter(|(_, s, _)| !walker.read_decls.contains(s))
        .cloned()
        .collect();
    Lowered {
        has_errors: walker.has_errors,
        program: walker.program,
        diagnostics: walker.diagnostics,
        unused,
    }
}

impl<'a> Lowerer<'a> {
    /// Records a diagnostic unless the same one (code, span, message) was already recorded.
    fn push(&mut self, diagnostic: Diagnostic) {
        let key = (
            diagnostic.code,
            diagnostic.primary_span().unwrap_or_default(),
            diagnostic.message.clone(),
        );
        if self.reported.insert(key) {
            if diagnostic.is_error() {
                self.has_errors = true;
            }
            self.diagnostics.push(diagnostic);
        }
    }

    /// An error with one labelled span.
    fn err(
        &mut self,
        code: &'static str,
        span: Span,
        msg: impl Into<String>,
        label: impl Into<String>,
    ) {
        self.push(Diagnostic::error(code, msg).with_primary(span, label));
    }

    /// The source text under a span.
    fn source_text(&self, span: Span) -> String {
        self.input
            .sources
            .get(span.file)
            .and_then(|f| f.text.get(span.range()))
            .unwrap_or("")
            .to_string()
    }

    fn lookup(&self, name: &str) -> Option<&Bind> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    /// Binds a name in the innermost scope.
    fn bind(&mut self, name: &str, binding: Bind) {
        if let Some(s) = self.scopes.last_mut() {
            s.insert(name.to_string(), binding);
        }
    }

    /// Every name in scope, sorted (the candidates of "did you mean").
    fn names_in_scope(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .scopes
            .iter()
            .flat_map(|s| s.keys().map(String::as_str))
            .collect();
        names.sort_unstable();
        names
    }

    /// Binds a declared name to its value: refuses a value too large, reports a second
    /// top-level declaration of the name and a `q` prefix, and records it for the unused lint.
    fn declare(&mut self, id: &ast::Ident, val: Val, what: &'static str) {
        let nodes = val_nodes(&val, MAX_PROGRAM_NODES);
        let val = share(&id.name, val);
        self.held_nodes = self.held_nodes.saturating_add(nodes);
        if self.held_nodes > MAX_PROGRAM_NODES {
            self.aborted = true;
            self.err(
                "E0215",
                id.span,
                format!(
                    "the declarations up to `{}` hold more than {MAX_PROGRAM_NODES} expression terms in all (each term is kept in memory until the program runs)",
                    id.name
                ),
                "too large in all",
            );
            self.bind(&id.name, Bind::Poison);
            return;
        }
        if self.lookup(&id.name).is_some() && self.scopes.len() == 1 && what != "loop variable" {
            if let Some(Bind::Val { decl, .. }) = self.scopes[0].get(&id.name) {
                if *decl != id.span {
                    let first = *decl;
                    self.push(
                        Diagnostic::error("E0202", format!("`{}` is declared twice", id.name))
                            .with_primary(id.span, "declared again here")
                            .with_secondary(first, "first declared here"),
                    );
                }
            }
        }
        if self.scopes.len() > 1 && what != "loop variable" {
            // inside a loop or def body: the block's own scope already binds it (the loop
            // variable, a def parameter or an earlier declaration of this iteration)
            if let Some(Bind::Val { decl, .. }) = self.scopes.last().and_then(|s| s.get(&id.name)) {
                if *decl != id.span {
                    let first = *decl;
                    self.push(
                        Diagnostic::error(
                            "E0202",
                            format!("`{}` is already declared in this block", id.name),
                        )
                        .with_primary(id.span, "declared again here")
                        .with_secondary(first, "first declared here"),
                    );
                }
            }
        }
        if id.name.starts_with('q') && what != "loop variable" {
            self.push(
                Diagnostic::warning("W0007", format!("name `{}` starts with `q`", id.name))
                    .with_primary(
                        id.span,
                        "Strawberry Fields reads `q` names as measured values",
                    )
                    .with_help("rename it so it does not start with `q`"),
            );
        }
        if what != "loop variable" && self.declared_spans.insert(id.span) {
            self.declarations.push((id.name.clone(), id.span, what));
        }
        self.bind(&id.name, Bind::Val { val, decl: id.span });
    }

    /// Takes one op or loop iteration from the unroll budget; false (after E0302) when it is
    /// spent or the walk was already stopped.
    fn spend(&mut self, span: Span) -> bool {
        if self.aborted {
            return false;
        }
        if self.unroll_budget == 0 {
            self.aborted = true;
            self.err(
                "E0302",
                span,
                format!("the program unrolls to more than {MAX_UNROLLED} operations and loop iterations"),
                "while unrolling this",
            );
            return false;
        }
        self.unroll_budget -= 1;
        true
    }

    /// Sets the program's mode count: the highest mode an op or an observable uses, plus one.
    fn count_modes(&mut self) {
        let mut max_mode: Option<usize> = None;
        for op in &self.program.ops {
            for &m in &op.modes {
                max_mode = Some(max_mode.map_or(m, |x: usize| x.max(m)));
            }
        }
        for o in &self.program.outputs {
            for e in &o.elements {
                visit_leaves(e, &mut |x| {
                    if let Expr::Observable(ob) = x {
                        let m = match ob.kind {
                            ObservableKind::X(m)
                            | ObservableKind::P(m)
                            | ObservableKind::N(m)
                            | ObservableKind::Quad(m, _) => Some(m),
                            ObservableKind::Norm => None,
                        };
                        if let Some(m) = m {
                            max_mode = Some(max_mode.map_or(m, |y: usize| y.max(m)));
                        }
                    }
                });
            }
        }
        self.program.modes = max_mode.map_or(0, |m| m + 1);
    }
}
