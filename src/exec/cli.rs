//! `cvc run` / `cvc grad` behind the command line: parameter files and seeded initialisation,
//! inputs and free-parameter bindings, and the report as JSON or human-readable tables.

use crate::exec::{Circuit, CompileOptions, ExecError, ModeStats};
use crate::ir::program::{ParamInit, Program};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Map, Value as J};

/// Errors of `cvc run` / `cvc grad` (all user-reachable: flags and files).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Exec(#[from] ExecError),
    #[error("{0}")]
    Usage(String),
    #[error("params file: {0}")]
    Params(String),
}

/// One output's Jacobian: per param name, the rows `d out[i] / d param[..]`.
pub type Jacobian = Vec<(String, Vec<Vec<f64>>)>;

/// What to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// `--input NAME=v1,v2,...` (inputs not given are zero).
    pub inputs: Vec<(String, Vec<f64>)>,
    /// Contents of `--params FILE.json` (`{"NAME": [flat values]}` or a checkpoint with such
    /// a `"params"` field); `None`: initialise from each param's `~ init` with `init_seed`.
    pub params_json: Option<String>,
    pub init_seed: u64,
    pub cutoff: Option<usize>,
    /// `--bind NAME=v` for free `{parameters}`.
    pub binds: Vec<(String, f64)>,
    /// Also compute the Jacobian of every output with respect to every param.
    pub grad: bool,
    pub max_bytes: Option<usize>,
    /// `--shots N`: outputs and mode statistics estimated from N measurement outcomes each
    /// (see [`crate::exec::shots`]); the Jacobian stays exact.
    pub shots: Option<usize>,
    /// Seed of the ChaCha8 generator the shots are drawn from.
    pub shot_seed: u64,
}

/// The result of one run.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub outputs: Vec<(String, Vec<f64>)>,
    pub modes: Vec<ModeStats>,
    pub norm: f64,
    /// The shot count when outputs and mode statistics are finite-shot estimates.
    pub shots: Option<usize>,
    /// Per output, per param: rows `d out[i] / d param[j]`.
    pub jacobian: Option<Vec<(String, Jacobian)>>,
}

/// Parses `NAME=v1,v2,...`.
pub fn parse_assignment(s: &str) -> Result<(String, Vec<f64>), CliError> {
    let (name, vals) = s
        .split_once('=')
        .ok_or_else(|| CliError::Usage(format!("expected NAME=VALUES, got `{s}`")))?;
    let vals = vals
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| CliError::Usage(format!("`{v}` in `{s}` is not a number")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((name.trim().to_string(), vals))
}

/// A standard normal sample (Box-Muller; `1 - u` keeps the log argument in (0, 1]).
fn std_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The flat parameter vector from every param's `~ init`, drawn in declaration order from a
/// ChaCha8 generator seeded with `seed`.
pub fn init_params(program: &Program, seed: u64) -> Vec<f64> {
    init_params_with(program, &mut ChaCha8Rng::seed_from_u64(seed))
}

/// The flat parameter vector from every param's `~ init`, in declaration order (row-major
/// within a param), drawn from `rng` (a training agent passes its own generator).
pub fn init_params_with(program: &Program, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut out = Vec::with_capacity(program.param_count());
    for p in &program.params {
        let n: usize = p.shape.iter().product();
        for _ in 0..n {
            out.push(match p.init {
                ParamInit::Zeros => 0.0,
                ParamInit::Const(v) => v,
                ParamInit::Normal { mean, std } => mean + std * std_normal(rng),
                ParamInit::Uniform { low, high } => low + (high - low) * rng.random::<f64>(),
            });
        }
    }
    out
}

/// Reads a params JSON (`{"NAME": [values]}`, a scalar as a number, or a checkpoint whose
/// `"params"` field has that shape) into the flat parameter vector.
pub fn params_from_json(program: &Program, text: &str) -> Result<Vec<f64>, CliError> {
    let v: J = serde_json::from_str(text).map_err(|e| CliError::Params(e.to_string()))?;
    let obj = match v.get("params") {
        Some(J::Object(o)) => o,
        _ => v
            .as_object()
            .ok_or_else(|| CliError::Params("expected a JSON object".to_string()))?,
    };
    let mut out = Vec::with_capacity(program.param_count());
    for p in &program.params {
        let n: usize = p.shape.iter().product();
        let vals: Vec<f64> = match obj.get(&p.name) {
            Some(J::Number(x)) => vec![x.as_f64().unwrap_or(f64::NAN)],
            Some(J::Array(a)) => flatten(a),
            Some(_) => {
                return Err(CliError::Params(format!(
                    "`{}` must be a number or an array of numbers",
                    p.name
                )))
            }
            None => {
                return Err(CliError::Params(format!(
                    "no values for param `{}`",
                    p.name
                )))
            }
        };
        if vals.len() != n || vals.iter().any(|x| !x.is_finite()) {
            return Err(CliError::Params(format!(
                "param `{}` needs {n} finite numbers, got {}",
                p.name,
                vals.len()
            )));
        }
        out.extend(vals);
    }
    Ok(out)
}

/// Row-major flattening of nested arrays (a checkpoint may keep the declared shape).
fn flatten(a: &[J]) -> Vec<f64> {
    let mut out = Vec::new();
    for x in a {
        match x {
            J::Array(inner) => out.extend(flatten(inner)),
            other => out.push(other.as_f64().unwrap_or(f64::NAN)),
        }
    }
    out
}

/// Compiles and runs `program` as `cvc run` / `cvc grad` do.
pub fn run_program(program: &Program, opts: &RunOptions) -> Result<RunReport, CliError> {
    let mut copts = CompileOptions {
        cutoff: opts.cutoff,
        ..CompileOptions::default()
    };
    if let Some(b) = opts.max_bytes {
        copts.max_bytes = b;
    }
    let mut c = Circuit::compile(program, &copts)?;

    // Free parameters.
    let mut free = vec![f64::NAN; c.free_names().len()];
    for (name, v) in &opts.binds {
        match c.free_names().iter().position(|n| n == name) {
            Some(i) => free[i] = *v,
            None => {
                return Err(CliError::Usage(format!(
                    "--bind {name}: the program has no free parameter `{{{name}}}`"
                )))
            }
        }
    }
    let unbound: Vec<&str> = c
        .free_names()
        .iter()
        .zip(&free)
        .filter(|(_, v)| v.is_nan())
        .map(|(n, _)| n.as_str())
        .collect();
    if !unbound.is_empty() {
        return Err(CliError::Usage(format!(
            "free parameters not bound (use --bind NAME=v): {}",
            unbound.join(", ")
        )));
    }
    c.set_free(&free)?;

    let params = match &opts.params_json {
        Some(text) => params_from_json(program, text)?,
        None => init_params(program, opts.init_seed),
    };
    c.bind_params(&params)?;

    // Inputs.
    let mut input = vec![0.0; program.input_count()];
    for (name, vals) in &opts.inputs {
        let i = program
            .inputs
            .iter()
            .position(|d| &d.name == name)
            .ok_or_else(|| CliError::Usage(format!("--input {name}: no such input")))?;
        let n: usize = program.inputs[i].shape.iter().product();
        if vals.len() != n {
            return Err(CliError::Usage(format!(
                "--input {name}: needs {n} value(s), got {}",
                vals.len()
            )));
        }
        let off = program.input_offset(i);
        input[off..off + n].copy_from_slice(vals);
    }

    let n_out = c.output_len();
    let mut out = vec![0.0; n_out];
    let np = c.param_count();
    let mut jac = vec![0.0; n_out * np];
    if opts.grad {
        c.jacobian(&input, &mut out, &mut jac, None)?;
    } else {
        c.eval(&input, &mut out)?;
    }
    let (mut modes, norm) = c.mode_stats();
    if let Some(shots) = opts.shots {
        let mut rng = ChaCha8Rng::seed_from_u64(opts.shot_seed);
        c.shot_outputs(shots, &mut rng, &mut out)?;
        modes = c.shot_mode_stats(shots, &mut rng)?;
    }
    let outputs: Vec<(String, Vec<f64>)> = c
        .outputs()
        .iter()
        .map(|o| (o.name.clone(), out[o.offset..o.offset + o.len].to_vec()))
        .collect();
    let jacobian = opts.grad.then(|| {
        c.outputs()
            .iter()
            .map(|o| {
                let per_param = program
                    .params
                    .iter()
                    .enumerate()
                    .map(|(pi, p)| {
                        let off = program.param_offset(pi);
                        let n: usize = p.shape.iter().product();
                        let rows = (o.offset..o.offset + o.len)
                            .map(|i| jac[i * np + off..i * np + off + n].to_vec())
                            .collect();
                        (p.name.clone(), rows)
                    })
                    .collect();
                (o.name.clone(), per_param)
            })
            .collect()
    });
    Ok(RunReport {
        outputs,
        modes,
        norm,
        shots: opts.shots,
        jacobian,
    })
}

impl RunReport {
    /// `{"outputs": {NAME: [values]}, "modes": [{"x","p","n","var_x","var_p"}], "norm",
    /// "jacobian"?: {OUTPUT: {PARAM: [[...]]}}}`.
    pub fn to_json(&self) -> J {
        let mut outputs = Map::new();
        for (n, v) in &self.outputs {
            outputs.insert(n.clone(), json!(v));
        }
        let modes: Vec<J> = self
            .modes
            .iter()
            .map(|m| json!({"x": m.x, "p": m.p, "n": m.n, "var_x": m.var_x, "var_p": m.var_p}))
            .collect();
        let mut root = Map::new();
        root.insert("outputs".into(), J::Object(outputs));
        root.insert("modes".into(), J::Array(modes));
        root.insert("norm".into(), json!(self.norm));
        if let Some(n) = self.shots {
            root.insert("shots".into(), json!(n));
        }
        if let Some(jac) = &self.jacobian {
            let mut j = Map::new();
            for (o, per) in jac {
                let mut m = Map::new();
                for (p, rows) in per {
                    m.insert(p.clone(), json!(rows));
                }
                j.insert(o.clone(), J::Object(m));
            }
            root.insert("jacobian".into(), J::Object(j));
        }
        J::Object(root)
    }

    /// Human-readable tables.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let fmt_vals = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.10}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self.shots {
            Some(n) => {
                let _ = writeln!(
                    s,
                    "outputs ({n}-shot estimates; norm and any jacobian exact)"
                );
            }
            None => {
                let _ = writeln!(s, "outputs");
            }
        }
        let w = self.outputs.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
        for (n, v) in &self.outputs {
            let _ = writeln!(s, "  {n:<w$}  [{}]", fmt_vals(v));
        }
        let _ = match self.shots {
            Some(n) => writeln!(
                s,
                "\nmodes (hbar = 2, {n}-shot estimates on the normalised state)"
            ),
            None => writeln!(s, "\nmodes (hbar = 2, unnormalised state)"),
        };
        let _ = writeln!(
            s,
            "  {:>4}  {:>14}  {:>14}  {:>14}  {:>14}  {:>14}",
            "mode", "<x>", "<p>", "<n>", "var(x)", "var(p)"
        );
        for (i, m) in self.modes.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {i:>4}  {:>14.10}  {:>14.10}  {:>14.10}  {:>14.10}  {:>14.10}",
                m.x, m.p, m.n, m.var_x, m.var_p
            );
        }
        let _ = writeln!(s, "\nnorm  {:.12}", self.norm);
        if let Some(jac) = &self.jacobian {
            let _ = writeln!(s, "\njacobian");
            for (o, per) in jac {
                for (p, rows) in per {
                    for (i, r) in rows.iter().enumerate() {
                        let _ = writeln!(s, "  d {o}[{i}] / d {p}  [{}]", fmt_vals(r));
                    }
                }
            }
        }
        s
    }
}
