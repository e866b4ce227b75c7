//! `def` definitions and their expansion: a def is bound like a name and its body lowered at
//! each use, with the parameters and mode names bound in a scope of their own.

use super::values::{Bind, DefInfo, Val};
use super::{Lowerer, MAX_NESTING};
use crate::diag::Diagnostic;
use crate::ir::program::Group;
use crate::sema::gates;
use crate::syntax::ast::{self, OpArg, Stmt};
use std::collections::HashMap;
use std::rc::Rc;

impl Lowerer<'_> {
    /// `def NAME(params) | modes:` binds the name to its definition (E0232 when an operation
    /// has that name).
    pub(super) fn define(
        &mut self,
        name: &ast::Ident,
        params: &[ast::Ident],
        modes: &[ast::Ident],
        body: &[Stmt],
    ) {
        if gates::lookup(&name.name).is_some() {
            self.err(
                "E0232",
                name.span,
                format!(
                    "`def {}` would shadow the operation of that name",
                    name.name
                ),
                "an operation already has this name",
            );
            return;
        }
        let info = DefInfo {
            name: name.name.clone(),
            params: params.to_vec(),
            modes: modes.to_vec(),
            body: body.to_vec(),
            span: name.span,
        };
        self.bind(&name.name, Bind::Def(Rc::new(info)));
    }

    /// The names of the defs in scope, sorted (the candidates of "did you mean").
    pub(super) fn def_names(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .scopes
            .iter()
            .flat_map(|scope| scope.iter())
            .filter(|(_, binding)| matches!(binding, Bind::Def(_)))
            .map(|(name, _)| name.as_str())
            .collect();
        names.sort_unstable();
        names
    }

    /// Expands a use of a `def`: checks its arguments and modes, then lowers the body with
    /// the parameters and mode names bound, as one drawing group.
    pub(super) fn expand_def(
        &mut self,
        s: &Stmt,
        def: &Rc<DefInfo>,
        args: Option<&[OpArg]>,
        modes: &[ast::Expr],
    ) {
        if self.expanding_defs.contains(&def.name) {
            self.push(
                Diagnostic::error(
                    "E0301",
                    format!("`{}` expands itself without end", def.name),
                )
                .with_primary(s.span, "uses itself here")
                .with_secondary(def.span, "defined here")
                .with_note(format!(
                    "expanding: {} -> {}",
                    self.expanding_defs.join(" -> "),
                    def.name
                )),
            );
            self.aborted = true;
            return;
        }
        if self.open_groups.len() >= MAX_NESTING {
            self.aborted = true;
            self.err(
                "E0302",
                s.span,
                format!("loops and defs are nested more than {MAX_NESTING} deep"),
                "too deeply nested",
            );
            return;
        }
        let args = args.unwrap_or(&[]);
        let mut arg_values = Vec::new();
        for a in args {
            match a {
                OpArg::Positional(e) => match self.eval(e) {
                    Some(v) => arg_values.push(v),
                    None => return,
                },
                OpArg::Keyword(k, _) => {
                    self.err(
                        "E0222",
                        k.span,
                        format!("`{}` takes no keyword arguments", def.name),
                        "keyword argument",
                    );
                    return;
                }
            }
        }
        if arg_values.len() != def.params.len() {
            self.push(
                Diagnostic::error(
                    "E0231",
                    format!(
                        "`{}` takes {} argument{}, found {}",
                        def.name,
                        def.params.len(),
                        if def.params.len() == 1 { "" } else { "s" },
                        arg_values.len()
                    ),
                )
                .with_primary(s.span, "wrong number of arguments")
                .with_secondary(def.span, "defined here"),
            );
            return;
        }
        let Some(mode_list) = self.mode_list(modes) else {
            return;
        };
        if mode_list.len() != def.modes.len() {
            let modes_span = modes
                .first()
                .map(|m| m.span.join(modes[modes.len() - 1].span))
                .unwrap_or(s.span);
            self.push(
                Diagnostic::error(
                    "E0226",
                    format!(
                        "`{}` acts on {} modes, found {}",
                        def.name,
                        def.modes.len(),
                        mode_list.len()
                    ),
                )
                .with_primary(modes_span, "wrong number of modes")
                .with_secondary(def.span, "defined here"),
            );
            return;
        }
        let id = self.next_group_id;
        self.next_group_id += 1;
        let label = self.source_text(s.span);
        self.open_groups.push(Group { id, label });
        // a def body sees the top-level names plus its own parameters (lexical scope)
        let caller_scopes: Vec<HashMap<String, Bind>> = self.scopes.drain(1..).collect();
        self.scopes.push(HashMap::new());
        for (p, v) in def.params.iter().zip(arg_values) {
            self.bind(
                &p.name,
                Bind::Val {
                    val: v,
                    decl: p.span,
                },
            );
        }
        for (m, (k, _)) in def.modes.iter().zip(&mode_list) {
            self.bind(
                &m.name,
                Bind::Val {
                    val: Val::Int(*k as i64),
                    decl: m.span,
                },
            );
        }
        self.expanding_defs.push(def.name.clone());
        self.statements(&def.body, false);
        self.expanding_defs.pop();
        self.scopes.truncate(1);
        self.scopes.extend(caller_scopes);
        self.open_groups.pop();
    }
}
