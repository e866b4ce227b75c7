//! A small builder for `Program`s in Rust code (tests, benchmarks, examples, callers without a
//! `.cv` file): inputs, params, gate ops and outputs over observables.

use crate::ir::program::{
    Arg, Expr, InputDecl, Observable, ObservableKind, Op, OutputDecl, ParamDecl, ParamInit,
    Program, Stat, Value,
};
use crate::source::Span;

/// Builds a [`Program`] step by step. Inputs and params are flat 1-D arrays.
#[derive(Clone, Debug)]
pub struct ProgramBuilder {
    program: Program,
}

/// Element `i` of input array `input`.
pub fn input(input: usize, index: usize) -> Expr {
    Expr::Input { input, index }
}

/// Element `i` of param array `param`.
pub fn param(param: usize, index: usize) -> Expr {
    Expr::Param { param, index }
}

/// A constant gate argument.
pub fn num(v: f64) -> Arg {
    Arg::Value(Value::Float(v))
}

/// `mean(kind)`.
pub fn mean(kind: ObservableKind) -> Expr {
    Expr::Observable(Observable {
        stat: Stat::Mean,
        kind,
    })
}

/// `var(kind)`.
pub fn var(kind: ObservableKind) -> Expr {
    Expr::Observable(Observable {
        stat: Stat::Var,
        kind,
    })
}

impl ProgramBuilder {
    pub fn new(name: &str, modes: usize, cutoff: usize) -> Self {
        ProgramBuilder {
            program: Program {
                name: name.to_string(),
                version: "1.0".to_string(),
                target: None,
                program_type: None,
                modes,
                cutoff: Some(cutoff),
                inputs: Vec::new(),
                params: Vec::new(),
                free_params: Vec::new(),
                outputs: Vec::new(),
                ops: Vec::new(),
            },
        }
    }

    /// Declares `input name[len]`; returns its index.
    pub fn input(&mut self, name: &str, len: usize) -> usize {
        self.program.inputs.push(InputDecl {
            name: name.to_string(),
            shape: vec![len],
            span: Span::default(),
        });
        self.program.inputs.len() - 1
    }

    /// Declares `param name[len] ~ init`; returns its index.
    pub fn param(&mut self, name: &str, len: usize, init: ParamInit) -> usize {
        self.program.params.push(ParamDecl {
            name: name.to_string(),
            shape: vec![len],
            init,
            span: Span::default(),
        });
        self.program.params.len() - 1
    }

    /// Appends `name(args) | modes`.
    pub fn op(&mut self, name: &str, args: Vec<Arg>, modes: &[usize]) -> &mut Self {
        self.program.ops.push(Op {
            name: name.to_string(),
            args,
            kwargs: Vec::new(),
            modes: modes.to_vec(),
            has_parens: true,
            span: Span::default(),
            groups: Vec::new(),
            inserted: None,
        });
        self
    }

    /// `output name = [elements]` (a vector output).
    pub fn output(&mut self, name: &str, elements: Vec<Expr>) -> &mut Self {
        self.program.outputs.push(OutputDecl {
            name: name.to_string(),
            shape: vec![elements.len()],
            elements,
            span: Span::default(),
        });
        self
    }

    pub fn build(&self) -> Program {
        self.program.clone()
    }
}

/// Parses a paper-circuit argument as written in `paper_circuit.json`: a number, `"x[k]"`
/// (input 0) or `"theta[i]"` (param 0).
pub fn paper_arg(v: &serde_json::Value) -> Option<Arg> {
    if let Some(f) = v.as_f64() {
        return Some(num(f));
    }
    let s = v.as_str()?;
    let (name, rest) = s.split_once('[')?;
    let i: usize = rest.strip_suffix(']')?.parse().ok()?;
    match name {
        "x" => Some(Arg::Expr(input(0, i))),
        "theta" => Some(Arg::Expr(param(0, i))),
        _ => None,
    }
}

/// The paper's policy circuit from its op list (`[{"gate", "args", "modes"}]`): inputs
/// `x[2]`, params `theta[n_params]`, output `expvals = [<X0>, <X1>, <P0>, <P1>, var X0,
/// var X1, var P0, var P1, <N0>, <N1>, norm]`.
pub fn paper_program(ops: &serde_json::Value, n_params: usize, cutoff: usize) -> Option<Program> {
    use ObservableKind::*;
    let mut b = ProgramBuilder::new("paper", 2, cutoff);
    b.input("x", 2);
    b.param(
        "theta",
        n_params,
        ParamInit::Normal {
            mean: 0.0,
            std: 0.1,
        },
    );
    for op in ops.as_array()? {
        let args = op["args"]
            .as_array()?
            .iter()
            .map(paper_arg)
            .collect::<Option<Vec<_>>>()?;
        let modes = op["modes"]
            .as_array()?
            .iter()
            .map(|m| m.as_u64().map(|m| m as usize))
            .collect::<Option<Vec<_>>>()?;
        b.op(op["gate"].as_str()?, args, &modes);
    }
    b.output(
        "expvals",
        vec![
            mean(X(0)),
            mean(X(1)),
            mean(P(0)),
            mean(P(1)),
            var(X(0)),
            var(X(1)),
            var(P(0)),
            var(P(1)),
            mean(N(0)),
            mean(N(1)),
            mean(Norm),
        ],
    );
    Some(b.build())
}
