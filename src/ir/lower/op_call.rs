//! Operation calls: an `Op(args) | modes` statement checked against its gate-table row
//! (arity, keywords, argument kinds, quoted numbers, mode count, backend) and appended to the
//! program; a `def`'s name goes to `defs.rs` instead. [`OpCall`] borrows the walker for the
//! checks of one call.

use super::consteval::is_measured_name;
use super::values::{Bind, Val};
use super::Lowerer;
use crate::diag::Diagnostic;
use crate::ir::expr::visit_leaves;
use crate::ir::print::gate_call_text;
use crate::ir::program::*;
use crate::sema::gates::{self, GateSpec, ModeCount, OpKind, ParamKind};
use crate::sema::{functions, suggest};
use crate::source::Span;
use crate::syntax::ast::{self, ExprKind, OpArg, Stmt};
use crate::syntax::parse_expr_text;
use std::collections::HashMap;

/// The checks of one operation call against its gate-table row; borrows the walker.
struct OpCall<'w, 'a, 's> {
    walker: &'w mut Lowerer<'a>,
    spec: &'static GateSpec,
    name: &'s ast::Ident,
}

/// Positional and keyword arguments, each `None` when a check failed.
type BoundArgs = (Option<Vec<Arg>>, Option<Vec<(String, Arg)>>);

impl Lowerer<'_> {
    /// One operation statement: a `def` is expanded, anything else is checked against the gate
    /// table and becomes one `Op`.
    pub(super) fn op(
        &mut self,
        s: &Stmt,
        name: &ast::Ident,
        args: Option<&[OpArg]>,
        modes: &[ast::Expr],
    ) {
        self.body_started = true;
        if !self.spend(s.span) {
            return;
        }
        match self.lookup(&name.name).cloned() {
            Some(Bind::Def(def)) => {
                self.expand_def(s, &def, args, modes);
                return;
            }
            Some(Bind::Poison) => return,
            _ => {}
        }
        let spec = gates::lookup(&name.name);
        let mode_list = self.mode_list(modes);
        let Some(spec) = spec else {
            self.unknown_op(name, args);
            return;
        };
        let Some(mode_list) = mode_list else { return };
        let mut call = OpCall {
            walker: self,
            spec,
            name,
        };
        let (positional, keywords) = call.bind_args(args, s.span);
        if !call.check_mode_count(mode_list.len(), modes, s.span) {
            return;
        }
        call.check_backend();
        let Some(positional) = positional else { return };
        let Some(keywords) = keywords else { return };
        call.check_domains(args.unwrap_or(&[]), &positional, &keywords, mode_list.len());
        let modes: Vec<usize> = mode_list.iter().map(|(m, _)| *m).collect();
        self.track_measurements(spec, name, &modes, s.span);
        for a in positional.iter().chain(keywords.iter().map(|(_, a)| a)) {
            if let Arg::Expr(e) = a {
                self.note_free(e);
            }
        }
        self.program.ops.push(Op {
            name: name.name.clone(),
            args: positional,
            kwargs: keywords,
            modes,
            has_parens: args.is_some(),
            span: s.span,
            groups: self.open_groups.clone(),
            inserted: None,
        });
    }

    /// E0229 with the nearest operation or def name; the arguments are still evaluated, for
    /// their own errors.
    fn unknown_op(&mut self, name: &ast::Ident, args: Option<&[OpArg]>) {
        let mut diagnostic =
            Diagnostic::error("E0229", format!("unknown operation `{}`", name.name))
                .with_primary(name.span, "not an operation or def");
        if let Some(g) = gates::suggest(&name.name) {
            diagnostic = diagnostic.with_help(format!("did you mean `{g}`?"));
        } else if let Some(f) = suggest::nearest(&name.name, self.def_names()) {
            diagnostic = diagnostic.with_help(format!("did you mean `{f}`?"));
        }
        self.push(diagnostic);
        for a in args.unwrap_or(&[]) {
            let e = match a {
                OpArg::Positional(e) | OpArg::Keyword(_, e) => e,
            };
            self.eval(e);
        }
    }

    /// W0005 for a gate on a measured mode; a measurement marks its modes, a preparation
    /// clears them.
    fn track_measurements(
        &mut self,
        spec: &GateSpec,
        name: &ast::Ident,
        modes: &[usize],
        span: Span,
    ) {
        if matches!(
            spec.kind,
            OpKind::Gate | OpKind::Channel | OpKind::Decomposition
        ) {
            if let Some(m) = modes.iter().find(|m| self.measured_modes.contains(m)) {
                let m = *m;
                self.push(
                    Diagnostic::warning(
                        "W0005",
                        format!("`{}` acts on mode {m} after it was measured", name.name),
                    )
                    .with_primary(span, "after a measurement")
                    .with_note(
                        "a measured mode holds the post-measurement state; prepare it again first",
                    ),
                );
            }
        }
        if spec.kind == OpKind::Measurement {
            self.measured_modes.extend(modes.iter().copied());
        } else if spec.kind == OpKind::Preparation {
            for m in modes {
                self.measured_modes.remove(m);
            }
        }
    }

    /// Adds the free `{parameters}` of an expression to the program, in order of first use.
    pub(super) fn note_free(&mut self, e: &Expr) {
        let mut names = Vec::new();
        visit_leaves(e, &mut |x| {
            if let Expr::Free(n) = x {
                names.push(n.clone());
            }
        });
        for n in names {
            if !self.program.free_params.contains(&n) {
                self.program.free_params.push(n);
            }
        }
    }

    /// The modes after `|`: integers from 0 or 1-D integer arrays, none repeated.
    pub(super) fn mode_list(&mut self, modes: &[ast::Expr]) -> Option<Vec<(usize, Span)>> {
        let mut out = Vec::new();
        let mut ok = true;
        for m in modes {
            match self.eval(m) {
                Some(Val::Int(i)) if (0..1_000_000).contains(&i) => out.push((i as usize, m.span)),
                Some(Val::Arr(a))
                    if a.shape.len() == 1
                        && a.data.iter().all(|x| matches!(x, Val::Int(i) if *i >= 0)) =>
                {
                    for x in a.data {
                        if let Val::Int(i) = x {
                            out.push((i as usize, m.span));
                        }
                    }
                }
                Some(Val::Int(i)) => {
                    self.err(
                        "E0227",
                        m.span,
                        format!("mode {i} is out of range"),
                        "modes are integers from 0",
                    );
                    ok = false;
                }
                Some(v) => {
                    self.err(
                        "E0227",
                        m.span,
                        format!(
                            "a mode must be a non-negative integer, found `{}`",
                            v.type_name()
                        ),
                        "not a mode",
                    );
                    ok = false;
                }
                None => ok = false,
            }
        }
        let mut first_use: HashMap<usize, Span> = HashMap::new();
        for &(m, span) in &out {
            if let Some(&first) = first_use.get(&m) {
                self.push(
                    Diagnostic::error("E0228", format!("mode {m} appears twice in one operation"))
                        .with_primary(span, "repeated here")
                        .with_secondary(first, "first here"),
                );
                ok = false;
                break;
            }
            first_use.insert(m, span);
        }
        ok.then_some(out)
    }
}

impl Lowerer<'_> {
    /// A `type tdm` program (its gate arguments may be per-time-bin arrays).
    fn is_tdm(&self) -> bool {
        self.program
            .program_type
            .as_ref()
            .is_some_and(|t| t.name == "tdm")
    }
}

impl OpCall<'_, '_, '_> {
    /// Binds the arguments to the gate table's parameters and converts them.
    fn bind_args(&mut self, args: Option<&[OpArg]>, span: Span) -> BoundArgs {
        let Some(args) = args else {
            if !self.spec.allows_no_parens() {
                let required: Vec<&str> = self
                    .spec
                    .params
                    .iter()
                    .filter(|p| p.default.is_none())
                    .map(|p| p.name)
                    .collect();
                self.walker.push(
                    Diagnostic::error("E0225", format!("`{}` needs arguments", self.name.name))
                        .with_primary(self.name.span, "written without parentheses")
                        .with_help(format!(
                            "give its required parameters: `{}({})`",
                            self.name.name,
                            required.join(", ")
                        ))
                        .with_note(
                            "only operations whose parameters all have defaults may omit `( )`",
                        ),
                );
                return (None, None);
            }
            return (Some(Vec::new()), Some(Vec::new()));
        };
        let mut ok = true;
        let mut given: Vec<Option<Span>> = vec![None; self.spec.params.len()];
        let mut positional = Vec::new();
        let mut keywords = Vec::new();
        let mut seen_keyword = false;
        for (i, a) in args.iter().enumerate() {
            match a {
                OpArg::Positional(e) => {
                    if seen_keyword {
                        if ok {
                            self.walker.err(
                                "E0223",
                                e.span,
                                "a positional argument after a keyword argument",
                                "move it before the keywords",
                            );
                        }
                        ok = false;
                        continue;
                    }
                    let kind = self.spec.params.get(i).map(|p| p.kind);
                    if i >= self.spec.params.len() && i < self.spec.max_positional() {
                        // Strawberry Fields' writer adds this argument (e.g. Fouriergate's
                        // fixed angle); Blackbird keeps it, SF's constructor would refuse it
                        self.walker.push(
                            Diagnostic::warning("W0009", format!("`{}` takes no argument here; Strawberry Fields' writer adds it", self.name.name))
                                .with_primary(e.span, "extra argument kept as written")
                                .with_note(signature(self.spec))
                                .with_help("remove it: Strawberry Fields' own loader rejects this argument"),
                        );
                        match self.arg(e, None) {
                            Some(a) => positional.push(a),
                            None => ok = false,
                        }
                        continue;
                    }
                    if i >= self.spec.params.len() {
                        let extra = match (args.get(self.spec.max_positional()), args.last()) {
                            (
                                Some(OpArg::Positional(a) | OpArg::Keyword(_, a)),
                                Some(OpArg::Positional(b) | OpArg::Keyword(_, b)),
                            ) => a.span.join(b.span),
                            _ => e.span,
                        };
                        ok = false;
                        if i > self.spec.max_positional() {
                            continue;
                        }
                        self.walker.push(
                            Diagnostic::error(
                                "E0220",
                                format!(
                                    "`{}` takes at most {} argument{}, found {}",
                                    self.name.name,
                                    self.spec.params.len(),
                                    if self.spec.params.len() == 1 { "" } else { "s" },
                                    args.len()
                                ),
                            )
                            .with_primary(extra, "extra arguments")
                            .with_note(signature(self.spec)),
                        );
                        continue;
                    }
                    given[i] = Some(e.span);
                    match self.arg(e, kind) {
                        Some(a) => positional.push(a),
                        None => ok = false,
                    }
                }
                OpArg::Keyword(k, e) => {
                    seen_keyword = true;
                    let Some(param_index) = self.spec.params.iter().position(|p| p.name == k.name)
                    else {
                        let names = self.spec.params.iter().map(|p| p.name);
                        let mut diagnostic = Diagnostic::error(
                            "E0222",
                            format!("`{}` has no parameter `{}`", self.name.name, k.name),
                        )
                        .with_primary(k.span, "unknown keyword")
                        .with_note(signature(self.spec));
                        if let Some(s) = suggest::nearest(&k.name, names) {
                            diagnostic = diagnostic.with_help(format!("did you mean `{s}`?"));
                        }
                        self.walker.push(diagnostic);
                        ok = false;
                        continue;
                    };
                    if let Some(prev) = given[param_index] {
                        self.walker.push(
                            Diagnostic::error(
                                "E0223",
                                format!("parameter `{}` is given twice", k.name),
                            )
                            .with_primary(k.span, "given again here")
                            .with_secondary(prev, "first given here"),
                        );
                        ok = false;
                        continue;
                    }
                    given[param_index] = Some(k.span);
                    match self.arg(e, Some(self.spec.params[param_index].kind)) {
                        Some(a) => keywords.push((k.name.clone(), a)),
                        None => ok = false,
                    }
                }
            }
        }
        let missing: Vec<&str> = self
            .spec
            .params
            .iter()
            .zip(&given)
            .filter(|(p, g)| p.default.is_none() && g.is_none())
            .map(|(p, _)| p.name)
            .collect();
        if !missing.is_empty() && ok {
            self.walker.push(
                Diagnostic::error(
                    "E0221",
                    format!(
                        "`{}` is missing required argument{} `{}`",
                        self.name.name,
                        if missing.len() == 1 { "" } else { "s" },
                        missing.join("`, `")
                    ),
                )
                .with_primary(span, "missing arguments")
                .with_note(signature(self.spec)),
            );
            ok = false;
        }
        if ok {
            (Some(positional), Some(keywords))
        } else {
            (None, None)
        }
    }

    /// One argument: evaluates it, reads quoted numbers, converts to an IR `Arg`.
    fn arg(&mut self, e: &ast::Expr, kind: Option<ParamKind>) -> Option<Arg> {
        let mut v = self.walker.eval(e)?;
        if let (Val::Str(s), false) = (&v, kind == Some(ParamKind::Str)) {
            if let Some(q) = self.quoted(s, e.span) {
                v = q;
            }
        }
        let bad = |call: &mut Self, what: &str, v: &Val| {
            call.walker.err(
                "E0224",
                e.span,
                format!("expected {what}, found `{}`", v.type_name()),
                "wrong type of argument",
            );
            None
        };
        match (kind, &v) {
            (Some(ParamKind::Str), Val::Str(_)) | (None, _) => {}
            (Some(ParamKind::Str), other) => return bad(self, "a string", other),
            (Some(ParamKind::Array), Val::Arr(_)) => {}
            (Some(ParamKind::Array), other @ (Val::Str(_) | Val::Bool(_))) => {
                return bad(self, "an array", other)
            }
            (Some(ParamKind::Real | ParamKind::Complex | ParamKind::Int), other @ Val::Str(_)) => {
                return bad(self, "a number", other)
            }
            (Some(ParamKind::Real), other @ Val::Complex(_)) => {
                return bad(self, "a real number", other)
            }
            // A time-domain program gives one value per time bin as an array; elsewhere an
            // array where a number belongs would reach the executor as a matrix.
            (Some(ParamKind::Real | ParamKind::Complex | ParamKind::Int), other @ Val::Arr(_))
                if !self.walker.is_tdm() =>
            {
                return bad(self, "a number", other)
            }
            (Some(ParamKind::Bool), other @ (Val::Str(_) | Val::Arr(_))) => {
                return bad(self, "`True` or `False`", other)
            }
            _ => {}
        }
        match v {
            Val::Sym(x) => Some(Arg::Expr(x)),
            other => self.walker.value_of(other, e.span).map(Arg::Value),
        }
    }

    /// A string argument of a numeric parameter: Strawberry Fields writes numbers and free
    /// parameters in quotes (`"0.5*pi"`, `"{a}**2"`); read it as what it means and warn.
    fn quoted(&mut self, s: &str, span: Span) -> Option<Val> {
        let offset = span.start as usize + 1;
        let e = parse_expr_text(span.file, s, offset, self.walker.input.dialect)?;
        if !only_constant_names(&e) {
            return None;
        }
        let v = self.walker.eval(&e)?;
        let clean = s.trim();
        self.walker.push(
            Diagnostic::warning(
                "W0001",
                format!("quoted value `\"{s}\"` is read as `{clean}`"),
            )
            .with_primary(span, "a number or expression in quotes")
            .with_help(format!("write `{clean}` without quotes")),
        );
        Some(v)
    }

    /// E0233 for every constant argument outside its parameter's domain (the gate table's
    /// `ParamSpec::domain`): `LossChannel(T)` with T outside [0, 1], `Thermal(n)` with n < 0,
    /// `Fock(n)` that is not a photon number below the cutoff, an `Interferometer` matrix that
    /// is not unitary or not one row per mode. Symbolic arguments are checked by the executor
    /// when their values are known, in the same words.
    fn check_domains(
        &mut self,
        written: &[OpArg],
        positional: &[Arg],
        keywords: &[(String, Arg)],
        modes: usize,
    ) {
        let cutoff = self.walker.program.cutoff;
        let mut bound: Vec<(usize, &Arg, Span)> = Vec::new();
        for (i, a) in positional.iter().enumerate() {
            if let Some(OpArg::Positional(e)) = written.get(i) {
                bound.push((i, a, e.span));
            }
        }
        for (k, a) in keywords {
            let index = self.spec.params.iter().position(|p| p.name == k);
            let span = written.iter().find_map(|w| match w {
                OpArg::Keyword(name, e) if name.name == *k => Some(e.span),
                _ => None,
            });
            if let (Some(i), Some(span)) = (index, span) {
                bound.push((i, a, span));
            }
        }
        for (i, a, span) in bound {
            let Some(p) = self.spec.params.get(i) else {
                continue;
            };
            let why = match a {
                Arg::Value(Value::Int(n)) => p.domain.check_real(p.name, *n as f64, cutoff),
                Arg::Value(Value::Float(x)) => p.domain.check_real(p.name, *x, cutoff),
                Arg::Value(Value::Array(m)) => {
                    p.domain.check_matrix(p.name, &m.shape, &m.data, modes)
                }
                _ => None,
            };
            if let Some(why) = why {
                self.walker.push(
                    Diagnostic::error("E0233", format!("{}: {why}", self.name.name))
                        .with_primary(span, "outside the parameter's domain")
                        .with_note(signature(self.spec)),
                );
            }
        }
    }

    /// E0226 unless the operation acts on `found` modes; true when it does.
    fn check_mode_count(&mut self, found: usize, modes: &[ast::Expr], span: Span) -> bool {
        let ok = match self.spec.modes {
            ModeCount::Exactly(k) => found == k,
            ModeCount::AtLeast(k) => found >= k,
        };
        if !ok {
            let want = match self.spec.modes {
                ModeCount::Exactly(k) => format!("{k}"),
                ModeCount::AtLeast(k) => format!("at least {k}"),
            };
            let modes_span = modes
                .first()
                .map(|m| m.span.join(modes[modes.len() - 1].span))
                .unwrap_or(span);
            self.walker.err(
                "E0226",
                modes_span,
                format!(
                    "`{}` acts on {want} mode{}, found {found}",
                    self.name.name,
                    if want == "1" { "" } else { "s" }
                ),
                format!("{found} mode{}", if found == 1 { "" } else { "s" }),
            );
        }
        ok
    }

    /// E0230 when the `target` backend does not run this operation.
    fn check_backend(&mut self) {
        let Some(target) = &self.walker.program.target else {
            return;
        };
        let backends = self.spec.backends;
        let ok = match target.name.as_str() {
            "fock" => backends.fock,
            "gaussian" => backends.gaussian,
            "bosonic" => backends.bosonic,
            "tf" => backends.tf,
            _ => return, // compiler targets (gbs, simulon_gaussian, ...) are not backends
        };
        if !ok {
            let target_name = target.name.clone();
            self.walker.push(
                Diagnostic::error(
                    "E0230",
                    format!(
                        "`{}` is not supported by the `{target_name}` backend",
                        self.name.name
                    ),
                )
                .with_primary(self.name.span, format!("not available on `{target_name}`"))
                .with_note("the `target` line picks the backend"),
            );
        }
    }
}

/// True when an expression (from a quoted string) names only constants, functions, free
/// parameters and `qN` — so reading it cannot pick up a user's variable.
fn only_constant_names(e: &ast::Expr) -> bool {
    match &e.kind {
        ExprKind::Name(n) => n == "pi" || is_measured_name(n).is_some(),
        ExprKind::Neg(a) | ExprKind::Pos(a) => only_constant_names(a),
        ExprKind::Binary(_, a, b) => only_constant_names(a) && only_constant_names(b),
        ExprKind::Call(f, args) => {
            functions::lookup(&f.name).is_some() && args.iter().all(only_constant_names)
        }
        ExprKind::Index(..)
        | ExprKind::List(_)
        | ExprKind::Str(_)
        | ExprKind::Bool(_)
        | ExprKind::Error => false,
        _ => true,
    }
}

/// "name(p1, p2=default, ...)" for notes.
fn signature(spec: &GateSpec) -> String {
    format!("signature: `{}`", gate_call_text(spec))
}
