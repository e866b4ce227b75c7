//! The statement walk of lowering: headers, includes, declarations (variables, inputs,
//! params, lets), loops and outputs; operations and defs go to `op_call.rs` and `defs.rs`.

use super::values::{scalar_type, Arr, Bind, Val};
use super::{Lowerer, MAX_NESTING, MAX_UNROLLED};
use crate::diag::Diagnostic;
use crate::ir::program::*;
use crate::sema::suggest;
use crate::source::Span;
use crate::syntax::ast::{self, DeclValue, LoopIter, Stmt, StmtKind, TypeName};
use crate::syntax::Dialect;
use num_complex::Complex64;
use std::collections::HashMap;

/// The value of an input or param: one symbolic leaf per element (`leaf(flat index)`), a
/// scalar when the shape is empty.
fn symbolic_value(shape: &[usize], leaf: impl Fn(usize) -> Expr) -> Val {
    if shape.is_empty() {
        return Val::Sym(leaf(0));
    }
    let n: usize = shape.iter().product();
    Val::Arr(Arr {
        dtype: Some(ScalarType::Float),
        shape: shape.to_vec(),
        data: (0..n).map(|i| Val::Sym(leaf(i))).collect(),
    })
}

impl Lowerer<'_> {
    /// Lowers a block in order, stopping when an error aborted the walk. `top`: the block is
    /// a file's top level (not a loop or def body).
    pub(super) fn statements(&mut self, stmts: &[Stmt], top: bool) {
        for s in stmts {
            if self.aborted {
                return;
            }
            self.statement(s, top);
        }
    }

    fn statement(&mut self, s: &Stmt, top: bool) {
        match &s.kind {
            StmtKind::Name(id) => {
                if self.include_stack.len() == 1 {
                    self.header_order(s.span, "name");
                    self.program.name = id.name.clone();
                }
            }
            StmtKind::Version(v, _) => {
                if self.include_stack.len() == 1 {
                    self.header_order(s.span, "version");
                    self.program.version = v.clone();
                }
            }
            StmtKind::Target(name, opts) | StmtKind::Type(name, opts) => {
                let is_target = matches!(s.kind, StmtKind::Target(..));
                self.header(s, is_target, name, opts);
            }
            StmtKind::Include(path, sp) => self.include(path, *sp),
            StmtKind::Decl {
                ty,
                array,
                name,
                shape,
                value,
            } => self.declaration(*ty, *array, name, shape.as_deref(), value),
            StmtKind::Op { name, args, modes } => self.op(s, name, args.as_deref(), modes),
            StmtKind::For {
                ty,
                var,
                iter,
                body,
            } => self.for_loop(s, *ty, var, iter, body),
            StmtKind::Input { name, shape } => {
                self.not_in_block(top, s.span, "input");
                self.input_decl(s, name, shape);
            }
            StmtKind::Param { name, shape, init } => {
                self.not_in_block(top, s.span, "param");
                self.param_decl(s, name, shape, init);
            }
            StmtKind::Let { name, value } => match self.eval(value) {
                Some(v) => self.declare(name, v, "let"),
                None => self.bind(&name.name, Bind::Poison),
            },
            StmtKind::Output { name, value } => {
                self.not_in_block(top, s.span, "output");
                self.output(s, name, value);
            }
            StmtKind::Def {
                name,
                params,
                modes,
                body,
            } => {
                self.not_in_block(top, s.span, "def");
                self.define(name, params, modes, body);
            }
        }
    }

    /// `target NAME (options)` or `type NAME (options)`: the options' values, and the
    /// cutoff from `cutoff_dim`. Only the root file's header lines count.
    fn header(
        &mut self,
        s: &Stmt,
        is_target: bool,
        name: &ast::Ident,
        opts: &[(ast::Ident, ast::Expr)],
    ) {
        let mut options = Vec::new();
        for (k, v) in opts {
            if let Some(val) = self.eval(v) {
                if let Some(value) = self.value_of(val, v.span) {
                    options.push((k.name.clone(), value));
                }
            }
        }
        if is_target {
            for (key, value) in &options {
                if key == "cutoff_dim" {
                    match value {
                        Value::Int(n) if *n >= 1 => self.program.cutoff = Some(*n as usize),
                        _ => {
                            let span = opts
                                .iter()
                                .find(|(k, _)| k.name == "cutoff_dim")
                                .map(|(_, e)| e.span)
                                .unwrap_or(s.span);
                            self.err(
                                "E0271",
                                span,
                                "`cutoff_dim` must be a positive integer",
                                "not a positive integer",
                            );
                        }
                    }
                }
            }
        }
        let header = Header {
            name: name.name.clone(),
            options,
        };
        if self.include_stack.len() == 1 {
            if is_target {
                self.program.target = Some(header);
            } else {
                self.program.program_type = Some(header);
            }
        }
    }

    /// `input NAME[shape]`: a value set by the caller at every evaluation.
    fn input_decl(&mut self, s: &Stmt, name: &ast::Ident, shape: &[ast::Expr]) {
        let Some(shape) = self.shape_of(shape) else {
            self.bind(&name.name, Bind::Poison);
            return;
        };
        let input = self.program.inputs.len();
        let val = symbolic_value(&shape, |index| Expr::Input { input, index });
        self.program.inputs.push(InputDecl {
            name: name.name.clone(),
            shape,
            span: s.span,
        });
        self.declare(name, val, "input");
    }

    /// `param NAME[shape] ~ init`: a trainable parameter and its initialiser.
    fn param_decl(&mut self, s: &Stmt, name: &ast::Ident, shape: &[ast::Expr], init: &ast::Init) {
        let (Some(shape), Some(init)) = (self.shape_of(shape), self.initialiser(init)) else {
            self.bind(&name.name, Bind::Poison);
            return;
        };
        let param = self.program.params.len();
        let val = symbolic_value(&shape, |index| Expr::Param { param, index });
        self.program.params.push(ParamDecl {
            name: name.name.clone(),
            shape,
            init,
            span: s.span,
        });
        self.declare(name, val, "param");
    }

    /// `output NAME = value`: a real scalar or array whose leaves may be observables.
    fn output(&mut self, s: &Stmt, name: &ast::Ident, value: &ast::Expr) {
        self.in_output = true;
        let evaluated = self.eval(value);
        self.in_output = false;
        let Some(evaluated) = evaluated else { return };
        let (shape, vals) = match evaluated {
            Val::Arr(a) => (a.shape, a.data),
            other => (Vec::new(), vec![other]),
        };
        let mut elements = Vec::new();
        for x in vals {
            match self.expr_of(&x, value.span) {
                Some(e) => elements.push(e),
                None => return,
            }
        }
        for e in &elements {
            self.note_free(e);
        }
        if self.program.outputs.iter().any(|o| o.name == name.name) {
            self.err(
                "E0202",
                name.span,
                format!("output `{}` is declared twice", name.name),
                "declared again here",
            );
        }
        self.program.outputs.push(OutputDecl {
            name: name.name.clone(),
            shape,
            elements,
            span: s.span,
        });
    }

    /// E0107 for a header line after the first operation.
    fn header_order(&mut self, span: Span, what: &str) {
        if self.body_started {
            self.err(
                "E0107",
                span,
                format!("`{what}` must come before the program's statements"),
                "header line out of place",
            );
        }
    }

    /// E0108 for a top-level-only statement inside a loop or def.
    fn not_in_block(&mut self, top: bool, span: Span, what: &str) {
        if !top {
            self.err(
                "E0108",
                span,
                format!("`{what}` is only allowed at the top level"),
                "inside a loop or def",
            );
        }
    }

    /// Lowers an included file's statements in place (its header lines do not count).
    fn include(&mut self, path: &str, sp: Span) {
        let Some(fid) = self.input.includes.get(&sp).copied() else {
            // the loader already reported why it is missing
            return;
        };
        if self.include_stack.contains(&fid) {
            self.err(
                "E0304",
                sp,
                format!("`{path}` includes itself (an include cycle)"),
                "cycle closes here",
            );
            return;
        }
        let Some(file) = self.input.asts.get(&fid) else {
            return;
        };
        self.include_stack.push(fid);
        let was = self.body_started;
        self.statements(&file.stmts, true);
        self.body_started = was;
        self.include_stack.pop();
    }

    /// A declared shape: positive integer dimensions, at most [`MAX_UNROLLED`] elements.
    pub(super) fn shape_of(&mut self, dims: &[ast::Expr]) -> Option<Vec<usize>> {
        let mut out = Vec::new();
        for d in dims {
            match self.eval(d)? {
                Val::Int(n) if n >= 1 && n <= MAX_UNROLLED as i64 => out.push(n as usize),
                _ => {
                    self.err(
                        "E0212",
                        d.span,
                        "a shape must be positive integers",
                        "not a positive integer",
                    );
                    return None;
                }
            }
        }
        if out
            .iter()
            .try_fold(1usize, |a, &b| a.checked_mul(b))
            .map(|n| n > MAX_UNROLLED)
            .unwrap_or(true)
        {
            let sp = dims
                .first()
                .map(|d| d.span.join(dims[dims.len() - 1].span))
                .unwrap_or_default();
            self.err("E0212", sp, "this shape is too large", "too many elements");
            return None;
        }
        Some(out)
    }

    /// A param's initialiser: `zeros`, `const(v)`, `normal(mu, sigma)`, `uniform(lo, hi)`.
    fn initialiser(&mut self, init: &ast::Init) -> Option<ParamInit> {
        let mut args = Vec::new();
        for a in &init.args {
            let v = self.eval(a)?;
            match v.real_const() {
                Some(x) => args.push(x),
                None => {
                    self.err(
                        "E0251",
                        a.span,
                        "initialiser arguments must be real constants",
                        "not a real constant",
                    );
                    return None;
                }
            }
        }
        let want = match init.name.name.as_str() {
            "zeros" => 0,
            "const" => 1,
            "normal" | "uniform" => 2,
            other => {
                let mut d = Diagnostic::error("E0250", format!("unknown initialiser `{other}`"))
                    .with_primary(init.name.span, "not an initialiser")
                    .with_help(
                        "use one of `zeros`, `const(v)`, `normal(mu, sigma)`, `uniform(lo, hi)`",
                    );
                if let Some(s) = suggest::nearest(other, ["zeros", "const", "normal", "uniform"]) {
                    d = d.with_note(format!("did you mean `{s}`?"));
                }
                self.push(d);
                return None;
            }
        };
        if args.len() != want {
            self.err(
                "E0251",
                init.span,
                format!(
                    "`{}` takes {want} argument{}, found {}",
                    init.name.name,
                    if want == 1 { "" } else { "s" },
                    args.len()
                ),
                "wrong number of arguments",
            );
            return None;
        }
        Some(match init.name.name.as_str() {
            "zeros" => ParamInit::Zeros,
            "const" => ParamInit::Const(args[0]),
            "normal" => {
                if args[1] < 0.0 {
                    self.err(
                        "E0251",
                        init.span,
                        "`normal` needs sigma >= 0",
                        "negative sigma",
                    );
                    return None;
                }
                ParamInit::Normal {
                    mean: args[0],
                    std: args[1],
                }
            }
            _ => {
                if args[0] > args[1] {
                    self.err("E0251", init.span, "`uniform` needs lo <= hi", "lo > hi");
                    return None;
                }
                ParamInit::Uniform {
                    low: args[0],
                    high: args[1],
                }
            }
        })
    }

    /// `TYPE [array] NAME[shape] = value`; the name is poisoned when the value had an error.
    fn declaration(
        &mut self,
        ty: TypeName,
        array: bool,
        name: &ast::Ident,
        shape: Option<&[ast::Expr]>,
        value: &DeclValue,
    ) {
        if !self.declaration_value(ty, array, name, shape, value) {
            self.bind(&name.name, Bind::Poison);
        }
    }

    /// Declares the value; false when the declaration had an error.
    fn declaration_value(
        &mut self,
        ty: TypeName,
        array: bool,
        name: &ast::Ident,
        shape: Option<&[ast::Expr]>,
        value: &DeclValue,
    ) -> bool {
        let dtype = scalar_type(ty);
        let val = match value {
            DeclValue::Rows(rows) => {
                let mut data = Vec::new();
                let mut cols = None;
                for (row, sp) in rows {
                    if let Some(c) = cols {
                        if c != row.len() {
                            self.err(
                                "E0206",
                                *sp,
                                format!("this row has {} values, the first row {c}", row.len()),
                                "row of a different length",
                            );
                            return false;
                        }
                    }
                    cols = Some(row.len());
                    for e in row {
                        let v = self.eval(e);
                        let Some(v) = v else { return false };
                        let Some(v) = self.convert(v, ty, e.span) else {
                            return false;
                        };
                        data.push(v);
                    }
                }
                let shp = vec![rows.len(), cols.unwrap_or(0)];
                Val::Arr(Arr {
                    dtype: Some(dtype),
                    shape: shp,
                    data,
                })
            }
            DeclValue::Expr(e) => {
                let Some(v) = self.eval(e) else { return false };
                match v {
                    Val::Arr(a) => {
                        let mut data = Vec::new();
                        for x in a.data {
                            let Some(x) = self.convert(x, ty, e.span) else {
                                return false;
                            };
                            data.push(x);
                        }
                        Val::Arr(Arr {
                            dtype: Some(dtype),
                            shape: a.shape,
                            data,
                        })
                    }
                    other if array => {
                        let Some(x) = self.convert(other, ty, e.span) else {
                            return false;
                        };
                        Val::Arr(Arr {
                            dtype: Some(dtype),
                            shape: vec![1, 1],
                            data: vec![x],
                        })
                    }
                    other => match self.convert(other, ty, e.span) {
                        Some(x) => x,
                        None => return false,
                    },
                }
            }
        };
        if let (Val::Arr(a), false) = (&val, array) {
            self.err(
                "E0205",
                name.span,
                format!(
                    "`{}` is declared `{}` but its value is an array",
                    name.name,
                    ty.as_str()
                ),
                "write `array` after the type",
            );
            let _ = a;
            return false;
        }
        if let Some(sh) = shape {
            let Some(declared) = self.shape_of(sh) else {
                return false;
            };
            if let Val::Arr(a) = &val {
                let n: usize = a.shape.iter().product();
                let m: usize = declared.iter().product();
                if n != m
                    || (declared.len() == a.shape.len()
                        && declared != a.shape
                        && declared.len() != 1)
                {
                    self.err(
                        "E0207",
                        name.span,
                        format!(
                            "`{}` is declared with shape {:?} but its value has shape {:?}",
                            name.name, declared, a.shape
                        ),
                        "shape mismatch",
                    );
                    return false;
                }
            }
        }
        self.declare(name, val, "variable");
        true
    }

    /// Converts a value to a declared scalar type (§3: `int n = 5/2` truncates in `.xbb`,
    /// is an error in `.cv`).
    pub(super) fn convert(&mut self, v: Val, ty: TypeName, span: Span) -> Option<Val> {
        let bad = |l: &mut Self, v: &Val| {
            l.err(
                "E0205",
                span,
                format!(
                    "expected a value of type `{}`, found `{}`",
                    ty.as_str(),
                    v.type_name()
                ),
                "wrong type",
            );
            None
        };
        match (ty, v) {
            (TypeName::Int, Val::Int(i)) => Some(Val::Int(i)),
            (TypeName::Int, Val::Float(f)) => {
                if f.fract() == 0.0 && f.abs() < 9.0e15 {
                    Some(Val::Int(f as i64))
                } else if self.input.dialect == Dialect::Xbb && f.is_finite() && f.abs() < 9.0e15 {
                    Some(Val::Int(f.trunc() as i64))
                } else {
                    self.push(
                        Diagnostic::error("E0205", format!("`{f:?}` is not an integer"))
                            .with_primary(span, "declared `int`")
                            .with_note("`.xbb` files truncate silently; `.cv` files refuse"),
                    );
                    None
                }
            }
            (TypeName::Float, Val::Int(i)) => Some(Val::Float(i as f64)),
            (TypeName::Float, v @ (Val::Float(_) | Val::Sym(_))) => Some(v),
            (TypeName::Complex, Val::Int(i)) => Some(Val::Complex(Complex64::new(i as f64, 0.0))),
            (TypeName::Complex, Val::Float(f)) => Some(Val::Complex(Complex64::new(f, 0.0))),
            (TypeName::Complex, v @ Val::Complex(_)) => Some(v),
            (TypeName::Bool, v @ Val::Bool(_)) => Some(v),
            (TypeName::Str, v @ Val::Str(_)) => Some(v),
            (_, v) => bad(self, &v),
        }
    }

    /// `for VAR in range(...)` or `for VAR in [list]`: the body once per value, each
    /// iteration in its own scope and drawing group.
    fn for_loop(
        &mut self,
        s: &Stmt,
        ty: Option<TypeName>,
        var: &ast::Ident,
        iter: &LoopIter,
        body: &[Stmt],
    ) {
        let values: Vec<Val> = match iter {
            LoopIter::Range(r) => {
                let (a, b, c) = &**r;
                let mut ints = Vec::new();
                for e in [Some(a), Some(b), c.as_ref()].into_iter().flatten() {
                    match self.eval(e) {
                        Some(Val::Int(i)) => ints.push(i),
                        Some(v) => {
                            self.err(
                                "E0240",
                                e.span,
                                format!("a loop range needs integers, found `{}`", v.type_name()),
                                "not an integer",
                            );
                            return;
                        }
                        None => return,
                    }
                }
                let (start, stop) = (ints[0], ints[1]);
                let step = ints.get(2).copied().unwrap_or(1);
                if step == 0 {
                    let sp = c.as_ref().map(|e| e.span).unwrap_or(s.span);
                    self.err("E0240", sp, "a loop step cannot be zero", "zero step");
                    return;
                }
                let count = if step > 0 {
                    (stop.saturating_sub(start)).max(0).saturating_add(step - 1) / step
                } else {
                    (start.saturating_sub(stop))
                        .max(0)
                        .saturating_add(-step - 1)
                        / -step
                };
                if count as u64 > self.unroll_budget as u64 {
                    self.aborted = true;
                    self.err(
                        "E0302",
                        s.span,
                        format!("this loop runs {count} times, more than the program may unroll ({MAX_UNROLLED})"),
                        "too many iterations",
                    );
                    return;
                }
                (0..count).map(|k| Val::Int(start + k * step)).collect()
            }
            LoopIter::List(items) => {
                let mut v = Vec::new();
                for e in items {
                    match self.eval(e) {
                        Some(x) => v.push(x),
                        None => return,
                    }
                }
                v
            }
        };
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
        for v in values {
            if !self.spend(s.span) {
                return;
            }
            let v = match ty {
                Some(t) => match self.convert(v, t, var.span) {
                    Some(v) => v,
                    None => return,
                },
                None => v,
            };
            let label = format!("for {} = {}", var.name, self.val_text(&v));
            let id = self.next_group_id;
            self.next_group_id += 1;
            self.open_groups.push(Group { id, label });
            self.scopes.push(HashMap::new());
            self.bind(
                &var.name,
                Bind::Val {
                    val: v,
                    decl: var.span,
                },
            );
            self.statements(body, false);
            self.scopes.pop();
            self.open_groups.pop();
            if self.aborted {
                return;
            }
        }
    }
}
