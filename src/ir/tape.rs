//! The scalar expression tape: IR [`Expr`]s flattened into a plain indexed `Vec<Node>` with
//! equal subexpressions shared, evaluated forward and differentiated in reverse mode.
//!
//! Nodes are appended in topological order (children before parents), so a forward sweep in
//! index order and a reverse sweep in the opposite order are all that evaluation and
//! differentiation need. Leaves are constants, inputs, params (flat indices), free
//! `{parameters}`, measured values `qN` and observable slots (expectation values of the final
//! state, filled in by the executor before the output nodes are evaluated).
//!
//! Derivative conventions at non-smooth points (documented because tests pin them):
//! `abs'(0) = 0`, `sign' = 0`, `min`/`max` send the gradient to the first argument on a tie,
//! `clip(x, lo, hi)` sends it to `x` for `lo <= x <= hi` and to the active bound otherwise,
//! `pow(a, b)` gives `d/db = a^b ln a` only for `a > 0` (0 elsewhere, where it is undefined or
//! the real power is not differentiable in `b`).

use crate::ir::expr::{fold_dag, SharedMemo};
use crate::ir::program::{
    pow_real, BinaryOp, Expr, Func, Observable, ObservableKind, Program, Stat,
};
use std::collections::HashMap;

/// Index of a node in a [`Tape`].
pub type NodeId = u32;

/// Errors building a tape from IR expressions.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TapeError {
    #[error("function {func:?} takes {expected} argument(s), got {got}")]
    Arity {
        func: Func,
        expected: &'static str,
        got: usize,
    },
    #[error("input {input} element {index} is out of range")]
    InputIndex { input: usize, index: usize },
    #[error("param {param} element {index} is out of range")]
    ParamIndex { param: usize, index: usize },
    #[error("an observable ({0:?}) may only appear in an output expression")]
    ObservableOutsideOutput(Observable),
    #[error("var() of the norm is not defined")]
    VarOfNorm,
}

/// The four arithmetic operations (`**` and the two-argument functions are [`Node::Func2`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Binary {
    Add,
    Sub,
    Mul,
    Div,
}

/// An observable as a hashable key (the quadrature angle by its bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ObsKey {
    X(usize),
    P(usize),
    Quad(usize, u64),
    N(usize),
    Norm,
}

/// A tape node. Leaves hold flat indices; interior nodes hold the ids of their children,
/// which are always smaller than their own id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant, by its bit pattern (so nodes can be hashed for sharing).
    Const(u64),
    /// Flat index into the input vector.
    Input(usize),
    /// Flat index into the parameter vector.
    Param(usize),
    /// Index into [`Tape::free_names`].
    Free(usize),
    /// Outcome of a measurement on this mode.
    Measured(usize),
    /// Index into [`Tape::observables`].
    Obs(usize),
    Neg(NodeId),
    Binary(Binary, NodeId, NodeId),
    /// A one-argument function (`sqrt` .. `sign`); values from [`Func::apply_real`].
    Func1(Func, NodeId),
    /// `pow` (and `**`), `atan2`, `min`, `max`.
    Func2(Func, NodeId, NodeId),
    /// `clip(x, lo, hi)`.
    Clip(NodeId, NodeId, NodeId),
}

/// What a node's value depends on (the executor uses this to split the work between
/// parameter binding, per-input evaluation and the outputs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Deps {
    pub input: bool,
    pub param: bool,
    pub free: bool,
    pub measured: bool,
    pub obs: bool,
}

impl Deps {
    fn or(self, o: Deps) -> Deps {
        Deps {
            input: self.input | o.input,
            param: self.param | o.param,
            free: self.free | o.free,
            measured: self.measured | o.measured,
            obs: self.obs | o.obs,
        }
    }
}

/// An observable requested by the outputs: a statistic of one kind.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObsSlot {
    pub stat: Stat,
    pub kind: ObservableKind,
}

/// Leaf values for one forward evaluation.
#[derive(Clone, Copy, Debug, Default)]
pub struct Leaves<'a> {
    pub inputs: &'a [f64],
    pub params: &'a [f64],
    pub free: &'a [f64],
    pub measured: &'a [f64],
    pub obs: &'a [f64],
}

/// Gradients of the leaves, accumulated (`+=`) by [`Tape::reverse`]. Empty slices are skipped.
#[derive(Debug, Default)]
pub struct LeafGrads<'a> {
    pub inputs: &'a mut [f64],
    pub params: &'a mut [f64],
    pub free: &'a mut [f64],
    pub obs: &'a mut [f64],
}

/// The scalar tape.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    nodes: Vec<Node>,
    deps: Vec<Deps>,
    share: HashMap<Node, NodeId>,
    obs: Vec<ObsSlot>,
    /// Keyed by (is variance, observable).
    obs_index: HashMap<(bool, ObsKey), usize>,
    /// Names of free parameters, indexed by `Node::Free`.
    pub free_names: Vec<String>,
    input_len: Vec<usize>,
    input_off: Vec<usize>,
    param_len: Vec<usize>,
    param_off: Vec<usize>,
    /// The node each shared `let` was recorded as.
    shared: SharedMemo<NodeId>,
}

fn obs_key(kind: ObservableKind) -> ObsKey {
    match kind {
        ObservableKind::X(m) => ObsKey::X(m),
        ObservableKind::P(m) => ObsKey::P(m),
        ObservableKind::Quad(m, phi) => ObsKey::Quad(m, phi.to_bits()),
        ObservableKind::N(m) => ObsKey::N(m),
        ObservableKind::Norm => ObsKey::Norm,
    }
}

impl Tape {
    /// An empty tape for the inputs, params and free parameters of `program`.
    pub fn for_program(program: &Program) -> Tape {
        let sizes = |shape: &Vec<usize>| shape.iter().product::<usize>();
        let input_len: Vec<usize> = program.inputs.iter().map(|d| sizes(&d.shape)).collect();
        let param_len: Vec<usize> = program.params.iter().map(|d| sizes(&d.shape)).collect();
        let offsets = |lens: &[usize]| {
            let mut acc = 0;
            lens.iter()
                .map(|l| {
                    let o = acc;
                    acc += l;
                    o
                })
                .collect::<Vec<_>>()
        };
        Tape {
            input_off: offsets(&input_len),
            param_off: offsets(&param_len),
            input_len,
            param_len,
            free_names: program.free_params.clone(),
            ..Tape::default()
        }
    }

    /// A tape over flat leaf vectors: one input array of `inputs` elements and one param array
    /// of `params` elements (for tests and hand-built expressions).
    pub fn flat(inputs: usize, params: usize) -> Tape {
        Tape {
            input_off: vec![0],
            input_len: vec![inputs],
            param_off: vec![0],
            param_len: vec![params],
            ..Tape::default()
        }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    pub fn node(&self, id: NodeId) -> Node {
        self.nodes[id as usize]
    }

    pub fn deps(&self, id: NodeId) -> Deps {
        self.deps[id as usize]
    }

    /// Observables the outputs use, indexed by `Node::Obs`.
    pub fn observables(&self) -> &[ObsSlot] {
        &self.obs
    }

    /// Appends `node` unless an equal node exists (shared subexpressions).
    pub fn push(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.share.get(&node) {
            return id;
        }
        let d = match node {
            Node::Const(_) => Deps::default(),
            Node::Input(_) => Deps {
                input: true,
                ..Deps::default()
            },
            Node::Param(_) => Deps {
                param: true,
                ..Deps::default()
            },
            Node::Free(_) => Deps {
                free: true,
                ..Deps::default()
            },
            Node::Measured(_) => Deps {
                measured: true,
                ..Deps::default()
            },
            Node::Obs(_) => Deps {
                obs: true,
                ..Deps::default()
            },
            Node::Neg(a) | Node::Func1(_, a) => self.deps[a as usize],
            Node::Binary(_, a, b) | Node::Func2(_, a, b) => {
                self.deps[a as usize].or(self.deps[b as usize])
            }
            Node::Clip(a, b, c) => self.deps[a as usize]
                .or(self.deps[b as usize])
                .or(self.deps[c as usize]),
        };
        let id = self.nodes.len() as NodeId;
        self.nodes.push(node);
        self.deps.push(d);
        self.share.insert(node, id);
        id
    }

    pub fn constant(&mut self, v: f64) -> NodeId {
        // -0.0 and 0.0 are the same constant for every purpose here.
        let v = if v == 0.0 { 0.0 } else { v };
        self.push(Node::Const(v.to_bits()))
    }

    fn free_index(&mut self, name: &str) -> usize {
        match self.free_names.iter().position(|n| n == name) {
            Some(i) => i,
            None => {
                self.free_names.push(name.to_string());
                self.free_names.len() - 1
            }
        }
    }

    /// Index of an observable slot (shared between outputs).
    pub fn observable(&mut self, o: Observable) -> Result<usize, TapeError> {
        if o.stat == Stat::Var && o.kind == ObservableKind::Norm {
            return Err(TapeError::VarOfNorm);
        }
        let key = (o.stat == Stat::Var, obs_key(o.kind));
        if let Some(&i) = self.obs_index.get(&key) {
            return Ok(i);
        }
        self.obs.push(ObsSlot {
            stat: o.stat,
            kind: o.kind,
        });
        self.obs_index.insert(key, self.obs.len() - 1);
        Ok(self.obs.len() - 1)
    }

    /// Adds a gate-argument expression (observables are rejected).
    pub fn add_expr(&mut self, e: &Expr) -> Result<NodeId, TapeError> {
        self.add(e, false)
    }

    /// Adds an output expression (observables allowed).
    pub fn add_output(&mut self, e: &Expr) -> Result<NodeId, TapeError> {
        self.add(e, true)
    }

    /// Records `e` children first; a shared `let` is recorded once per tape, and equal
    /// nodes are shared by [`Tape::push`], so the nodes and their order are those of the
    /// expression with every let inlined.
    fn add(&mut self, e: &Expr, allow_obs: bool) -> Result<NodeId, TapeError> {
        let mut memo = std::mem::take(&mut self.shared);
        let r = fold_dag(e, &mut memo, &mut |x, ids: &[NodeId]| {
            self.record(x, ids, allow_obs)
        });
        self.shared = memo;
        r
    }

    /// The node of `e` whose children were recorded as `ids`.
    fn record(&mut self, e: &Expr, ids: &[NodeId], allow_obs: bool) -> Result<NodeId, TapeError> {
        Ok(match e {
            Expr::Const(v) => self.constant(*v),
            Expr::Input { input, index } => {
                match (self.input_off.get(*input), self.input_len.get(*input)) {
                    (Some(&o), Some(&l)) if *index < l => self.push(Node::Input(o + index)),
                    _ => {
                        return Err(TapeError::InputIndex {
                            input: *input,
                            index: *index,
                        })
                    }
                }
            }
            Expr::Param { param, index } => {
                match (self.param_off.get(*param), self.param_len.get(*param)) {
                    (Some(&o), Some(&l)) if *index < l => self.push(Node::Param(o + index)),
                    _ => {
                        return Err(TapeError::ParamIndex {
                            param: *param,
                            index: *index,
                        })
                    }
                }
            }
            Expr::Free(name) => {
                let i = self.free_index(name);
                self.push(Node::Free(i))
            }
            Expr::Measured(m) => self.push(Node::Measured(*m)),
            Expr::Observable(o) => {
                if !allow_obs {
                    return Err(TapeError::ObservableOutsideOutput(*o));
                }
                let i = self.observable(*o)?;
                self.push(Node::Obs(i))
            }
            Expr::Neg(_) => self.fold(Node::Neg(ids[0])),
            Expr::Binary(op, ..) => {
                let (a, b) = (ids[0], ids[1]);
                self.fold(match op {
                    BinaryOp::Add => Node::Binary(Binary::Add, a, b),
                    BinaryOp::Sub => Node::Binary(Binary::Sub, a, b),
                    BinaryOp::Mul => Node::Binary(Binary::Mul, a, b),
                    BinaryOp::Div => Node::Binary(Binary::Div, a, b),
                    BinaryOp::Pow => Node::Func2(Func::Pow, a, b),
                })
            }
            Expr::Call(f, _) => self.call(*f, ids)?,
            // a shared node is its expression's node
            Expr::Let(_) => ids[0],
        })
    }

    fn const_value(&self, id: NodeId) -> Option<f64> {
        match self.nodes[id as usize] {
            Node::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }

    /// Pushes `node`, or its value as a constant when all its children are constants.
    fn fold(&mut self, node: Node) -> NodeId {
        let (children, n) = node.children();
        let mut vals = [0.0; 3];
        for (v, &c) in vals.iter_mut().zip(&children[..n]) {
            match self.const_value(c) {
                Some(x) => *v = x,
                None => return self.push(node),
            }
        }
        self.constant(node.value(&vals))
    }

    fn call(&mut self, f: Func, ids: &[NodeId]) -> Result<NodeId, TapeError> {
        let arity = |expected: &'static str, ok: bool| {
            if ok {
                Ok(())
            } else {
                Err(TapeError::Arity {
                    func: f,
                    expected,
                    got: ids.len(),
                })
            }
        };
        match f {
            Func::Atan2 | Func::Pow => {
                arity("2", ids.len() == 2)?;
                Ok(self.fold(Node::Func2(f, ids[0], ids[1])))
            }
            Func::Min | Func::Max => {
                // n-ary min/max as a left fold of binary ones (ties go to the earlier argument).
                arity("at least 1", !ids.is_empty())?;
                let mut acc = ids[0];
                for &b in &ids[1..] {
                    acc = self.fold(Node::Func2(f, acc, b));
                }
                Ok(acc)
            }
            Func::Clip => {
                arity("3", ids.len() == 3)?;
                Ok(self.fold(Node::Clip(ids[0], ids[1], ids[2])))
            }
            _ => {
                arity("1", ids.len() == 1)?;
                Ok(self.fold(Node::Func1(f, ids[0])))
            }
        }
    }
    /// Forward sweep over every node: `values[i]` = value of node `i`.
    pub fn forward(&self, leaves: &Leaves, values: &mut [f64]) {
        self.forward_range(leaves, values, 0..self.nodes.len());
    }

    /// Forward sweep over the listed nodes only (in the given order, which must be
    /// increasing); their children must already hold values.
    pub fn forward_subset(&self, leaves: &Leaves, values: &mut [f64], ids: &[NodeId]) {
        for &i in ids {
            values[i as usize] = self.eval_node(leaves, values, i as usize);
        }
    }

    pub fn forward_range(
        &self,
        leaves: &Leaves,
        values: &mut [f64],
        range: std::ops::Range<usize>,
    ) {
        for i in range {
            values[i] = self.eval_node(leaves, values, i);
        }
    }

    #[inline]
    fn eval_node(&self, l: &Leaves, v: &[f64], i: usize) -> f64 {
        let get = |s: &[f64], k: usize| s.get(k).copied().unwrap_or(0.0);
        match self.nodes[i] {
            Node::Const(b) => f64::from_bits(b),
            Node::Input(k) => get(l.inputs, k),
            Node::Param(k) => get(l.params, k),
            Node::Free(k) => get(l.free, k),
            Node::Measured(k) => get(l.measured, k),
            Node::Obs(k) => get(l.obs, k),
            node => {
                let (children, n) = node.children();
                let mut vals = [0.0; 3];
                for (x, &c) in vals.iter_mut().zip(&children[..n]) {
                    *x = v[c as usize];
                }
                node.value(&vals)
            }
        }
    }

    /// Reverse sweep. `adj` holds the seeds (d loss / d node) on entry and the adjoint of every
    /// node on exit; leaf adjoints are added into `grads`. `values` from a forward sweep.
    pub fn reverse(&self, values: &[f64], adj: &mut [f64], grads: &mut LeafGrads) {
        self.reverse_upto(values, adj, grads, self.nodes.len());
    }

    /// Reverse sweep over nodes `0..end` only (nodes at or above `end` must carry no seed).
    pub fn reverse_upto(&self, values: &[f64], adj: &mut [f64], grads: &mut LeafGrads, end: usize) {
        for i in (0..end).rev() {
            self.reverse_node(values, adj, grads, i);
        }
    }

    /// Reverse sweep over the listed nodes, last first (`ids` increasing). Each node pushes its
    /// adjoint into its children once; a caller splitting the sweep into phases must list
    /// every node in exactly one phase, later phases holding only smaller ids.
    pub fn reverse_nodes(
        &self,
        values: &[f64],
        adj: &mut [f64],
        grads: &mut LeafGrads,
        ids: &[NodeId],
    ) {
        for &i in ids.iter().rev() {
            self.reverse_node(values, adj, grads, i as usize);
        }
    }

    #[inline]
    fn reverse_node(&self, values: &[f64], adj: &mut [f64], grads: &mut LeafGrads, i: usize) {
        fn add(s: &mut [f64], k: usize, g: f64) {
            if let Some(x) = s.get_mut(k) {
                *x += g;
            }
        }
        let g = adj[i];
        if g == 0.0 {
            return;
        }
        match self.nodes[i] {
            Node::Const(_) | Node::Measured(_) => {}
            Node::Input(k) => add(grads.inputs, k, g),
            Node::Param(k) => add(grads.params, k, g),
            Node::Free(k) => add(grads.free, k, g),
            Node::Obs(k) => add(grads.obs, k, g),
            Node::Neg(a) => adj[a as usize] -= g,
            Node::Func1(f, a) => {
                let x = values[a as usize];
                adj[a as usize] += g * func1_deriv(f, x, values[i]);
            }
            Node::Binary(op, a, b) => {
                let (x, y) = (values[a as usize], values[b as usize]);
                let (da, db) = binary_deriv(op, x, y);
                adj[a as usize] += g * da;
                adj[b as usize] += g * db;
            }
            Node::Func2(f, a, b) => {
                let (x, y) = (values[a as usize], values[b as usize]);
                let (da, db) = func2_deriv(f, x, y, values[i]);
                adj[a as usize] += g * da;
                adj[b as usize] += g * db;
            }
            Node::Clip(a, lo, hi) => {
                let (x, l, h) = (values[a as usize], values[lo as usize], values[hi as usize]);
                // min(max(x, lo), hi), the branches of `Func::apply_real`.
                let inner = if l > x { lo } else { a };
                let target = if h < values[inner as usize] {
                    hi
                } else {
                    inner
                };
                adj[target as usize] += g;
            }
        }
    }

    /// Params (flat indices) that node `id` depends on.
    pub fn params_of(&self, id: NodeId) -> Vec<usize> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack = vec![id];
        let mut out = Vec::new();
        while let Some(i) = stack.pop() {
            if std::mem::replace(&mut seen[i as usize], true) {
                continue;
            }
            match self.nodes[i as usize] {
                Node::Param(k) => out.push(k),
                node => {
                    let (children, n) = node.children();
                    stack.extend_from_slice(&children[..n]);
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Convenience: value of one node with a fresh buffer (allocates; not for hot loops).
    pub fn eval(&self, id: NodeId, leaves: &Leaves) -> f64 {
        let mut v = vec![0.0; self.nodes.len()];
        self.forward_range(leaves, &mut v, 0..id as usize + 1);
        v[id as usize]
    }
}

impl Node {
    /// The children of an arithmetic node (up to three; leaves have none).
    fn children(&self) -> ([NodeId; 3], usize) {
        match *self {
            Node::Neg(a) | Node::Func1(_, a) => ([a, 0, 0], 1),
            Node::Binary(_, a, b) | Node::Func2(_, a, b) => ([a, b, 0], 2),
            Node::Clip(a, b, c) => ([a, b, c], 3),
            _ => ([0; 3], 0),
        }
    }

    /// The value of an arithmetic node given its children's values (in [`Node::children`]
    /// order); functions by [`Func::apply_real`], the definition constant folding uses too.
    fn value(&self, x: &[f64; 3]) -> f64 {
        match *self {
            Node::Neg(_) => -x[0],
            Node::Binary(op, _, _) => match op {
                Binary::Add => x[0] + x[1],
                Binary::Sub => x[0] - x[1],
                Binary::Mul => x[0] * x[1],
                Binary::Div => x[0] / x[1],
            },
            Node::Func1(f, _) | Node::Func2(f, _, _) => f.apply_real(&x[..]),
            Node::Clip(..) => Func::Clip.apply_real(&x[..]),
            _ => f64::NAN,
        }
    }
}

/// d f(x) / dx for a one-argument function, given `y = f(x)` (reused where it saves work).
pub fn func1_deriv(f: Func, x: f64, y: f64) -> f64 {
    match f {
        Func::Sqrt => 0.5 / y,
        Func::Exp => y,
        Func::Log => 1.0 / x,
        Func::Sin => x.cos(),
        Func::Cos => -x.sin(),
        Func::Tan => 1.0 + y * y,
        Func::Arcsin => 1.0 / (1.0 - x * x).sqrt(),
        Func::Arccos => -1.0 / (1.0 - x * x).sqrt(),
        Func::Arctan => 1.0 / (1.0 + x * x),
        Func::Sinh => x.cosh(),
        Func::Cosh => x.sinh(),
        Func::Tanh => 1.0 - y * y,
        Func::Arcsinh => 1.0 / (x * x + 1.0).sqrt(),
        Func::Arccosh => 1.0 / (x * x - 1.0).sqrt(),
        Func::Arctanh => 1.0 / (1.0 - x * x),
        Func::Abs => Func::Sign.apply_real(&[x]),
        Func::Sign => 0.0,
        // Not one-argument functions (never in a `Func1` node).
        Func::Atan2 | Func::Pow | Func::Min | Func::Max | Func::Clip => f64::NAN,
    }
}

/// (d op / dx, d op / dy).
fn binary_deriv(op: Binary, x: f64, y: f64) -> (f64, f64) {
    match op {
        Binary::Add => (1.0, 1.0),
        Binary::Sub => (1.0, -1.0),
        Binary::Mul => (y, x),
        Binary::Div => (1.0 / y, -x / (y * y)),
    }
}

/// (d f / dx, d f / dy) for a two-argument function, given `z = f(x, y)`.
pub fn func2_deriv(f: Func, x: f64, y: f64, z: f64) -> (f64, f64) {
    match f {
        Func::Pow => {
            // d/dx x^y = y x^(y-1); written without dividing by x so x = 0 works for y >= 1.
            let dx = if y == 0.0 {
                0.0
            } else {
                y * pow_real(x, y - 1.0)
            };
            let dy = if x > 0.0 { z * x.ln() } else { 0.0 };
            (dx, dy)
        }
        Func::Atan2 => {
            // atan2(y=x_arg, x=y_arg): d/dy = x/(x^2+y^2), d/dx = -y/(x^2+y^2).
            let r2 = x * x + y * y;
            if r2 == 0.0 {
                (0.0, 0.0)
            } else {
                (y / r2, -x / r2)
            }
        }
        // The branches of `Func::apply_real`: the gradient goes where the value came from.
        Func::Min => {
            if y < x {
                (0.0, 1.0)
            } else {
                (1.0, 0.0)
            }
        }
        Func::Max => {
            if y > x {
                (0.0, 1.0)
            } else {
                (1.0, 0.0)
            }
        }
        _ => (f64::NAN, f64::NAN),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::program::{BinaryOp as B, Expr as E, Func as F};

    fn p(i: usize) -> E {
        E::Param { param: 0, index: i }
    }
    fn x(i: usize) -> E {
        E::Input { input: 0, index: i }
    }
    fn c(v: f64) -> E {
        E::Const(v)
    }
    fn bin(op: B, a: E, b: E) -> E {
        E::Binary(op, Box::new(a), Box::new(b))
    }
    fn call(f: F, a: Vec<E>) -> E {
        E::Call(f, a)
    }

    #[test]
    fn a_shared_let_records_the_nodes_of_its_inlined_tree_in_the_same_order() {
        // let a = x0 * p0 + 2; let b = a * a - p1; out = sin(b) + x0 * b: the DAG and the
        // tree it stands for must give the same tape, node for node (hence the same values
        // and the same order of gradient accumulation)
        let a = bin(B::Add, bin(B::Mul, x(0), p(0)), c(2.0));
        let b = bin(B::Sub, bin(B::Mul, a.clone(), a.clone()), p(1));
        let tree = bin(
            B::Add,
            call(F::Sin, vec![b.clone()]),
            bin(B::Mul, x(0), b.clone()),
        );
        let sa = E::Let(crate::ir::program::SharedExpr::new("a", a.clone()));
        let sb = E::Let(crate::ir::program::SharedExpr::new(
            "b",
            bin(B::Sub, bin(B::Mul, sa.clone(), sa.clone()), p(1)),
        ));
        let dag = bin(
            B::Add,
            call(F::Sin, vec![sb.clone()]),
            bin(B::Mul, x(0), sb.clone()),
        );
        let mut t1 = Tape::flat(1, 2);
        let mut t2 = Tape::flat(1, 2);
        let (i1, i2) = (t1.add_expr(&tree).unwrap(), t2.add_expr(&dag).unwrap());
        assert_eq!((i1, t1.nodes()), (i2, t2.nodes()));
        // a second use of the let adds nothing
        assert_eq!(t2.add_expr(&sb).unwrap(), t1.add_expr(&b).unwrap());
        assert_eq!(t1.nodes(), t2.nodes());
    }

    /// Reverse-mode gradient of one expression vs central differences in every param/input.
    fn check_fd(e: &E, params: &[f64], inputs: &[f64]) {
        let mut t = Tape::flat(inputs.len(), params.len());
        let id = t.add_expr(e).expect("tape");
        let mut vals = vec![0.0; t.len()];
        t.forward(
            &Leaves {
                inputs,
                params,
                ..Leaves::default()
            },
            &mut vals,
        );
        let mut adj = vec![0.0; t.len()];
        adj[id as usize] = 1.0;
        let mut gp = vec![0.0; params.len()];
        let mut gi = vec![0.0; inputs.len()];
        t.reverse(
            &vals,
            &mut adj,
            &mut LeafGrads {
                params: &mut gp,
                inputs: &mut gi,
                ..LeafGrads::default()
            },
        );
        let f = |pp: &[f64], ii: &[f64]| {
            t.eval(
                id,
                &Leaves {
                    inputs: ii,
                    params: pp,
                    ..Leaves::default()
                },
            )
        };
        let h = 1e-6;
        for k in 0..params.len() {
            let (mut a, mut b) = (params.to_vec(), params.to_vec());
            a[k] += h;
            b[k] -= h;
            let fd = (f(&a, inputs) - f(&b, inputs)) / (2.0 * h);
            assert!(
                (fd - gp[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                "{e:?} param {k}: fd {fd} vs {}",
                gp[k]
            );
        }
        for k in 0..inputs.len() {
            let (mut a, mut b) = (inputs.to_vec(), inputs.to_vec());
            a[k] += h;
            b[k] -= h;
            let fd = (f(params, &a) - f(params, &b)) / (2.0 * h);
            assert!(
                (fd - gi[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                "{e:?} input {k}: fd {fd} vs {}",
                gi[k]
            );
        }
    }

    #[test]
    fn every_function_matches_finite_differences() {
        let params = [0.3, -0.7, 1.9];
        let inputs = [0.45];
        let unit = [
            F::Sin,
            F::Cos,
            F::Tan,
            F::Arcsin,
            F::Arccos,
            F::Arctan,
            F::Sinh,
            F::Cosh,
            F::Tanh,
            F::Arcsinh,
            F::Arctanh,
            F::Abs,
        ];
        for f in unit {
            check_fd(&call(f, vec![bin(B::Mul, p(0), x(0))]), &params, &inputs);
            check_fd(&call(f, vec![p(1)]), &params, &inputs);
        }
        for f in [F::Sqrt, F::Log, F::Arccosh, F::Exp] {
            check_fd(&call(f, vec![bin(B::Add, p(2), x(0))]), &params, &inputs);
        }
        check_fd(&call(F::Sign, vec![p(1)]), &params, &inputs);
        check_fd(&call(F::Atan2, vec![p(1), p(0)]), &params, &inputs);
        check_fd(&call(F::Atan2, vec![p(0), p(1)]), &params, &inputs);
        check_fd(&call(F::Pow, vec![p(2), p(0)]), &params, &inputs);
        check_fd(&bin(B::Pow, p(1), c(3.0)), &params, &inputs);
        check_fd(
            &bin(B::Pow, p(2), bin(B::Sub, x(0), p(1))),
            &params,
            &inputs,
        );
        check_fd(&call(F::Min, vec![p(0), p(1), x(0)]), &params, &inputs);
        check_fd(&call(F::Max, vec![p(0), p(1), x(0)]), &params, &inputs);
        for (lo, hi) in [(-1.0, 1.0), (0.5, 1.0), (-1.0, -0.8)] {
            check_fd(&call(F::Clip, vec![p(1), c(lo), c(hi)]), &params, &inputs);
        }
        check_fd(&call(F::Clip, vec![p(2), p(1), p(0)]), &params, &inputs);
        check_fd(
            &bin(
                B::Div,
                bin(B::Sub, p(0), E::Neg(Box::new(p(1)))),
                bin(B::Mul, p(2), x(0)),
            ),
            &params,
            &inputs,
        );
    }

    #[test]
    fn values_match_direct_evaluation() {
        let params = [0.3, -0.7];
        let e = bin(
            B::Add,
            call(F::Atan2, vec![p(0), p(1)]),
            bin(B::Pow, c(-2.0), c(3.0)),
        );
        let mut t = Tape::flat(0, 2);
        let id = t.add_expr(&e).unwrap();
        let v = t.eval(
            id,
            &Leaves {
                params: &params,
                ..Leaves::default()
            },
        );
        assert!((v - (0.3f64.atan2(-0.7) - 8.0)).abs() < 1e-15);
        // numpy conventions at the edges
        assert_eq!(Func::Sign.apply_real(&[0.0]), 0.0);
        assert_eq!(Func::Sign.apply_real(&[-0.0]).to_bits(), 0.0f64.to_bits());
        assert!(Func::Sign.apply_real(&[f64::NAN]).is_nan());
        assert_eq!(Func::Clip.apply_real(&[3.0, -1.0, 1.0]), 1.0);
        // lo > hi: numpy.clip(0, 2, 1) == 1 (the upper bound wins)
        assert_eq!(Func::Clip.apply_real(&[0.0, 2.0, 1.0]), 1.0);
        assert_eq!(Func::Min.apply_real(&[2.0, -1.0]), -1.0);
    }

    #[test]
    fn shares_equal_subexpressions_and_folds_constants() {
        let mut t = Tape::flat(1, 2);
        let a = t
            .add_expr(&call(F::Sin, vec![bin(B::Mul, p(0), x(0))]))
            .unwrap();
        let before = t.len();
        let b = t
            .add_expr(&call(F::Sin, vec![bin(B::Mul, p(0), x(0))]))
            .unwrap();
        assert_eq!(a, b);
        assert_eq!(t.len(), before);
        let k = t
            .add_expr(&bin(B::Mul, c(2.0), call(F::Cos, vec![c(0.0)])))
            .unwrap();
        assert_eq!(t.node(k), Node::Const(2.0f64.to_bits()));
        // A shared node receives gradient from both uses: d/dp (p*p + p) = 2p + 1.
        let e = bin(B::Add, bin(B::Mul, p(1), p(1)), p(1));
        let id = t.add_expr(&e).unwrap();
        let params = [0.0, 1.5];
        let inputs = [0.0];
        let mut vals = vec![0.0; t.len()];
        t.forward(
            &Leaves {
                params: &params,
                inputs: &inputs,
                ..Leaves::default()
            },
            &mut vals,
        );
        let mut adj = vec![0.0; t.len()];
        adj[id as usize] = 1.0;
        let mut g = [0.0; 2];
        t.reverse(
            &vals,
            &mut adj,
            &mut LeafGrads {
                params: &mut g,
                ..LeafGrads::default()
            },
        );
        assert!((g[1] - 4.0).abs() < 1e-15);
    }

    #[test]
    fn deps_and_errors() {
        let mut t = Tape::flat(1, 1);
        let a = t.add_expr(&bin(B::Mul, p(0), c(2.0))).unwrap();
        assert!(t.deps(a).param && !t.deps(a).input);
        let b = t.add_expr(&bin(B::Mul, p(0), x(0))).unwrap();
        assert!(t.deps(b).param && t.deps(b).input);
        let obs = E::Observable(Observable {
            stat: Stat::Mean,
            kind: ObservableKind::X(0),
        });
        assert!(matches!(
            t.add_expr(&obs),
            Err(TapeError::ObservableOutsideOutput(_))
        ));
        let o = t.add_output(&bin(B::Mul, obs.clone(), p(0))).unwrap();
        assert!(t.deps(o).obs);
        let o2 = t.add_output(&obs).unwrap();
        assert_eq!(t.observables().len(), 1);
        assert!(o2 < o);
        assert!(matches!(
            t.add_expr(&call(F::Atan2, vec![p(0)])),
            Err(TapeError::Arity { .. })
        ));
        assert!(matches!(
            t.add_expr(&E::Param { param: 0, index: 5 }),
            Err(TapeError::ParamIndex { .. })
        ));
    }
}
