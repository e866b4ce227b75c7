//! Parameter initialisation: the flat parameter vector of a `Program` drawn from every param's
//! `~ init`, or read from a params JSON (`{"NAME": [values]}` or a training checkpoint), and
//! the one named-parameter type training writes ([`NamedParams`]).

use crate::ir::program::{ParamInit, Program};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value as J;

/// A params JSON that does not fit the program (user-reachable: `--params FILE.json`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ParamsError(pub String);

/// Parameter values by param name (row-major within a param): the `"params"` object of a
/// params file `{"params": {"NAME": [values]}}`, and the `params` field training writes into
/// every checkpoint, so `cvc run --params`, `cvc grad --params` and `cvc eval` read one form.
pub type NamedParams = std::collections::BTreeMap<String, Vec<f64>>;

/// Names the flat parameter vector `flat` by `program`'s params (`None` when its length is not
/// the program's parameter count).
pub fn named_params(program: &Program, flat: &[f64]) -> Option<NamedParams> {
    if flat.len() != program.param_count() {
        return None;
    }
    let mut out = NamedParams::new();
    let mut at = 0;
    for p in &program.params {
        let n: usize = p.shape.iter().product();
        out.insert(p.name.clone(), flat[at..at + n].to_vec());
        at += n;
    }
    Some(out)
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

/// Reads a params JSON (`{"NAME": [values]}`, a scalar as a number, `{"params": {...}}`, or a
/// training checkpoint, whose `state.params` has that shape) into the flat parameter vector.
/// A key that names no param of the program is an error (a misspelt name would otherwise
/// leave its param at a value the user did not mean).
pub fn params_from_json(program: &Program, text: &str) -> Result<Vec<f64>, ParamsError> {
    let v: J = serde_json::from_str(text).map_err(|e| ParamsError(e.to_string()))?;
    let is_checkpoint = v.get("format").and_then(J::as_str) == Some("cvc-ppo-checkpoint");
    let obj = match (is_checkpoint, v.get("state").and_then(|s| s.get("params"))) {
        (true, Some(J::Object(o))) if !o.is_empty() => o,
        (true, _) => {
            return Err(ParamsError(
                "the checkpoint holds no named circuit parameters (an MLP policy, or written \
                 before checkpoints recorded them)"
                    .to_string(),
            ))
        }
        (false, _) => match v.get("params") {
            Some(J::Object(o)) => o,
            _ => v
                .as_object()
                .ok_or_else(|| ParamsError("expected a JSON object".to_string()))?,
        },
    };
    let mut unknown: Vec<&str> = obj
        .keys()
        .map(String::as_str)
        .filter(|k| !program.params.iter().any(|p| p.name == *k))
        .collect();
    if !unknown.is_empty() {
        unknown.sort_unstable();
        let names: Vec<&str> = program.params.iter().map(|p| p.name.as_str()).collect();
        return Err(ParamsError(format!(
            "no param named {} in the program (its params: {})",
            unknown
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", "),
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        )));
    }
    let mut out = Vec::with_capacity(program.param_count());
    for p in &program.params {
        let n: usize = p.shape.iter().product();
        let vals: Vec<f64> = match obj.get(&p.name) {
            Some(J::Number(x)) => vec![x.as_f64().unwrap_or(f64::NAN)],
            Some(J::Array(a)) => flatten(a),
            Some(_) => {
                return Err(ParamsError(format!(
                    "`{}` must be a number or an array of numbers",
                    p.name
                )))
            }
            None => return Err(ParamsError(format!("no values for param `{}`", p.name))),
        };
        if vals.len() != n || vals.iter().any(|x| !x.is_finite()) {
            return Err(ParamsError(format!(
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
