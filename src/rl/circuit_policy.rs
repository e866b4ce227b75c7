//! The photonic actor: a compiled `.cv` circuit as a `PolicyModel` (observation -> the file's
//! `input`, a named output -> the policy outputs (logits or a Gaussian's mean), gradients by
//! the executor's adjoint pass).

use super::policy::PolicyModel;
use crate::diag::render;
use crate::exec::{Circuit, CompileOptions};
use crate::ir::program::Program;
use rand_chacha::ChaCha8Rng;

/// The paper's re-uploading circuit, embedded so `cvc train` with no file trains it.
pub const DEFAULT_CIRCUIT: &str = include_str!("../../circuits/cartpole_reupload.cv");
/// The name the embedded circuit is compiled under (and copied to in a run directory).
pub const DEFAULT_CIRCUIT_NAME: &str = "cartpole_reupload.cv";

/// Compiles circuit source `text` (named `name`, for diagnostics and includes) to the IR;
/// errors come back rendered (plain text) as one message.
pub fn compile_source(name: &str, text: &str) -> Result<Program, String> {
    let c = crate::check_source(name, text, &crate::Options::default());
    match c.program {
        Some(p) => Ok(p),
        None => {
            let msg: String = c
                .diagnostics
                .iter()
                .filter(|d| d.is_error())
                .map(|d| render::render(d, &c.sources, false))
                .collect();
            Err(format!("{name}: the circuit does not compile:\n{msg}"))
        }
    }
}

/// Params drawn from their `~ init` with an agent's generator (the same draws as
/// `cvc run --init-seed`).
pub use crate::ir::params::init_params_with;

/// A compiled circuit acting as the policy: `logits = out[logits_offset .. + num_actions]`.
pub struct CircuitPolicy {
    circuit: Circuit,
    params: Vec<f64>,
    mask: Vec<bool>,
    logits_offset: usize,
    num_actions: usize,
    /// Full output vector and cotangent (the logits are a slice of the outputs).
    out: Vec<f64>,
    cot: Vec<f64>,
    /// Set when binding failed (cannot happen with the lengths the trainer passes); logits
    /// are then NaN so the PPO update skips rather than training on stale gates.
    broken: bool,
    norm_sum: f64,
    norm_n: usize,
    desc: String,
}

impl CircuitPolicy {
    /// Compiles `program` (at `cutoff`, or the file's own when `None`; with `operators`), checks that its inputs
    /// take `obs_dim` values and that output `logits` has `num_actions` elements (`flag` is
    /// the command-line flag that picks that output, for the message), and binds parameters
    /// drawn from each param's `~ init` with `rng`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        program: &Program,
        logits: &str,
        flag: &str,
        cutoff: Option<usize>,
        operators: crate::exec::Operators,
        obs_dim: usize,
        num_actions: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, String> {
        let opts = CompileOptions {
            cutoff,
            operators,
            ..CompileOptions::default()
        };
        let circuit = Circuit::compile(program, &opts).map_err(|e| e.to_string())?;
        if circuit.input_count() != obs_dim {
            return Err(format!(
                "the circuit's inputs take {} values, but the observation has {obs_dim}",
                circuit.input_count()
            ));
        }
        let info =
            circuit
                .outputs()
                .iter()
                .find(|o| o.name == logits)
                .ok_or_else(|| {
                    let names: Vec<&str> =
                        circuit.outputs().iter().map(|o| o.name.as_str()).collect();
                    format!(
                    "the circuit has no output `{logits}` (outputs: {}); pick one with {flag} NAME",
                    if names.is_empty() { "none".to_string() } else { names.join(", ") }
                )
                })?;
        if info.len != num_actions {
            return Err(format!(
                "output `{logits}` has {} elements, but the action space needs {num_actions}",
                info.len
            ));
        }
        let logits_offset = info.offset;
        let params = init_params_with(program, rng);
        let n_out = circuit.output_len();
        let mask = circuit.active_param_mask().to_vec();
        let desc = format!(
            "circuit:{} ({} modes, cutoff {}, {} params)",
            program.name,
            circuit.modes(),
            circuit.cutoff(),
            params.len()
        );
        let mut p = CircuitPolicy {
            circuit,
            params: Vec::new(),
            mask,
            logits_offset,
            num_actions,
            out: vec![0.0; n_out],
            cot: vec![0.0; n_out],
            broken: false,
            norm_sum: 0.0,
            norm_n: 0,
            desc,
        };
        p.set_params(&params);
        if p.broken {
            return Err("could not bind the initial parameters".into());
        }
        Ok(p)
    }

    /// The compiled circuit (for inspection and benchmarks).
    pub fn circuit(&self) -> &Circuit {
        &self.circuit
    }

    /// Squared norm of the last evaluated state: `sum |psi|^2` for a ket, `tr rho` for a
    /// density matrix (row-major over ket axes then bra axes, so the diagonal has stride D+1).
    /// The logits slice of the last evaluation's outputs (NaN when it failed), counting the
    /// state norm for `mean_state_norm`.
    fn read_logits(&mut self, ok: bool, logits: &mut [f64]) {
        if !ok {
            logits.iter_mut().for_each(|z| *z = f64::NAN);
            return;
        }
        let o = self.logits_offset;
        logits.copy_from_slice(&self.out[o..o + self.num_actions]);
        self.norm_sum += self.last_norm();
        self.norm_n += 1;
    }

    /// The output cotangent: `d_logits` on the logits, 0 elsewhere.
    fn set_cotangent(&mut self, d_logits: &[f64]) {
        let o = self.logits_offset;
        self.cot.iter_mut().for_each(|c| *c = 0.0);
        self.cot[o..o + self.num_actions].copy_from_slice(d_logits);
    }

    fn last_norm(&self) -> f64 {
        let s = self.circuit.final_state();
        if self.circuit.is_mixed() {
            let d = self.circuit.cutoff().pow(self.circuit.modes() as u32);
            (0..d).map(|i| s[i * d + i].re).sum()
        } else {
            s.iter().map(|z| z.norm_sqr()).sum()
        }
    }
}

impl PolicyModel for CircuitPolicy {
    fn num_params(&self) -> usize {
        self.params.len()
    }
    fn params(&self) -> &[f64] {
        &self.params
    }
    fn set_params(&mut self, params: &[f64]) {
        self.params.clear();
        self.params.extend_from_slice(params);
        // Binding builds every input-independent gate matrix once per parameter update, so
        // rollouts only rebuild the encoding gates.
        self.broken = self.circuit.bind_params(params).is_err();
    }
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    fn logits(&mut self, obs: &[f64], logits: &mut [f64]) {
        let ok = !self.broken && self.circuit.eval(obs, &mut self.out).is_ok();
        self.read_logits(ok, logits);
    }
    fn logits_vjp(&mut self, obs: &[f64], d_logits: &[f64], grad: &mut [f64]) {
        self.set_cotangent(d_logits);
        let r = self
            .circuit
            .eval_vjp(obs, &self.cot, &mut self.out, grad, None);
        if self.broken || r.is_err() {
            grad.iter_mut().for_each(|g| *g = f64::NAN);
        }
    }
    fn logits_for_vjp(&mut self, obs: &[f64], logits: &mut [f64]) {
        let ok = !self.broken && self.circuit.eval_for_vjp(obs, &mut self.out).is_ok();
        self.read_logits(ok, logits);
    }
    fn vjp_last(&mut self, _obs: &[f64], d_logits: &[f64], grad: &mut [f64]) {
        // The reverse pass over the states `logits_for_vjp` kept (its `obs`).
        self.set_cotangent(d_logits);
        if self.broken || self.circuit.vjp(&self.cot, grad).is_err() {
            grad.iter_mut().for_each(|g| *g = f64::NAN);
        }
    }
    fn l2_mask(&self) -> Vec<bool> {
        self.mask.clone()
    }
    fn mean_state_norm(&mut self) -> Option<f64> {
        let m = if self.norm_n > 0 {
            Some(self.norm_sum / self.norm_n as f64)
        } else {
            None
        };
        self.norm_sum = 0.0;
        self.norm_n = 0;
        m
    }
    fn describe(&self) -> String {
        self.desc.clone()
    }
}
