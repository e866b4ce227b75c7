//! One run of a program as `cvc run` / `cvc grad` make it: params from a JSON or seeded from
//! their `~ init`, inputs and free-parameter bindings by name, and the results as a report
//! (outputs, mode statistics, norm, optional shots and Jacobian).

use crate::exec::{Circuit, CompileOptions, ExecError, ModeStats};
use crate::ir::params::{init_params, params_from_json, ParamsError};
use crate::ir::program::Program;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Errors of running a program with [`RunOptions`] (all user-reachable: options and files).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Exec(#[from] ExecError),
    #[error("{0}")]
    Usage(String),
    #[error("params file: {0}")]
    Params(#[from] ParamsError),
    /// An output without a finite value (a division by zero in its expression, an overflow):
    /// never printed as NaN or null.
    #[error("output `{output}`[{index}] is {value}: its expression has no finite value here")]
    NonFinite {
        output: String,
        index: usize,
        value: f64,
    },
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
    /// `--operators sf|exact` ([`crate::exec::Operators`]).
    pub operators: crate::exec::Operators,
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

/// Compiles and runs `program` as `cvc run` / `cvc grad` do.
pub fn run_program(program: &Program, opts: &RunOptions) -> Result<RunReport, RunError> {
    let mut copts = CompileOptions {
        cutoff: opts.cutoff,
        operators: opts.operators,
        ..CompileOptions::default()
    };
    if let Some(b) = opts.max_bytes {
        copts.max_bytes = b;
    }
    if let Some(shots) = opts.shots {
        // Each estimate holds its draws (8 bytes each) before reducing them.
        let bytes = shots as u128 * 8;
        if bytes > copts.max_bytes as u128 {
            return Err(RunError::Usage(format!(
                "--shots {shots}: the draws of one estimate would take {bytes} bytes, over the \
                 limit of {} bytes; use fewer shots or raise the limit with --max-bytes",
                copts.max_bytes
            )));
        }
    }
    let mut c = Circuit::compile(program, &copts)?;

    // Free parameters.
    let mut free = vec![f64::NAN; c.free_names().len()];
    for (name, v) in &opts.binds {
        match c.free_names().iter().position(|n| n == name) {
            Some(i) => free[i] = *v,
            None => {
                return Err(RunError::Usage(format!(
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
        return Err(RunError::Usage(format!(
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
            .ok_or_else(|| RunError::Usage(format!("--input {name}: no such input")))?;
        let n: usize = program.inputs[i].shape.iter().product();
        if vals.len() != n {
            return Err(RunError::Usage(format!(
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
    for (name, values) in &outputs {
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(RunError::NonFinite {
                output: name.clone(),
                index,
                value,
            });
        }
    }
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
