//! The photonic actor: a compiled `.cv` circuit as a `PolicyModel` (observation -> the file's
//! `input`, a named output -> the policy outputs (logits or a Gaussian's mean), gradients by
//! the executor's adjoint pass), its outputs exact or shot estimates.
//!
//! Shots (`noise.shots = N > 0`). Every evaluation (rollout and update alike) replaces each
//! observable by the mean (or variance) of N outcomes sampled from the final state
//! ([`crate::exec::shots::ShotSampler`]), so the logits the action is drawn from, and those the
//! PPO objective is evaluated at, are what a chip would report. The gradient is the exact
//! Jacobian of the outputs (the adjoint pass over the same forward state) times the objective's
//! cotangent evaluated at the shot estimates: the mean of a finite-shot parameter-shift
//! Jacobian drawn independently of the estimates, so its expectation is that of the chip's
//! estimator without that estimator's extra variance (docs/noise.md, "Shots in training").

use super::policy::PolicyModel;
use crate::diag::render;
use crate::exec::shots::ShotSampler;
use crate::exec::{Circuit, CompileOptions, ExecError};
use crate::ir::program::Program;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The ChaCha8 stream of an agent's key that its shot outcomes come from (its own draws use
/// stream 0), so shots never shift the initialisation or action draws.
pub const SHOT_STREAM: u64 = 1;

/// The most outcomes per estimate training accepts: every step draws `shots` outcomes per
/// observable on each of `1 + epochs` evaluations, and the outcome buffer holds `shots` values.
pub const MAX_TRAINING_SHOTS: usize = 1_000_000;

/// A shot-limited policy's sampler and its generator.
struct Shots {
    sampler: ShotSampler,
    rng: ChaCha8Rng,
}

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

/// Why a circuit cannot act as the policy.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicyError {
    /// Its inputs or outputs do not fit the environment (the caller names both sides).
    Contract(String),
    /// Anything else: compiling, binding the initial parameters, shot estimates.
    Circuit(String),
}

impl std::fmt::Display for PolicyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PolicyError::Contract(m) | PolicyError::Circuit(m) => f.write_str(m),
        }
    }
}

impl From<PolicyError> for String {
    fn from(e: PolicyError) -> String {
        e.to_string()
    }
}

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
    /// Why binding the current parameters failed (a param outside a gate's domain, e.g. a
    /// loss transmissivity above 1): logits are then NaN, so no update trains on stale gates,
    /// and the trainer stops with this message ([`PolicyModel::fault`]).
    broken: Option<String>,
    /// Why the last evaluation failed (an input outside a gate's domain, a sampler error);
    /// `None` after a successful one.
    last_fault: Option<String>,
    norm_sum: f64,
    norm_n: usize,
    desc: String,
    /// `Some` when the outputs are shot estimates.
    shots: Option<Shots>,
}

impl CircuitPolicy {
    /// Compiles `program` (at `cutoff`, or the file's own when `None`; with `operators`), checks that its inputs
    /// take `obs_dim` values and that output `logits` has `num_actions` elements (`flag` is
    /// the command-line flag that picks that output, for the message), and binds parameters
    /// drawn from each param's `~ init` with `rng`. `shots > 0`: outputs are estimates from
    /// that many outcomes per observable, drawn from stream [`SHOT_STREAM`] of `rng`'s key;
    /// an output that reads `norm()` (no measurement estimates it) is refused, and so is a
    /// circuit the sampler cannot measure (tried once on a zero observation).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        program: &Program,
        logits: &str,
        flag: &str,
        cutoff: Option<usize>,
        operators: crate::exec::Operators,
        obs_dim: usize,
        num_actions: usize,
        shots: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, PolicyError> {
        if shots > 0 {
            check_measurable(program, logits).map_err(PolicyError::Circuit)?;
        }
        let opts = CompileOptions {
            cutoff,
            operators,
            ..CompileOptions::default()
        };
        let circuit =
            Circuit::compile(program, &opts).map_err(|e| PolicyError::Circuit(e.to_string()))?;
        if circuit.input_count() != obs_dim {
            return Err(PolicyError::Contract(format!(
                "the circuit's inputs take {} values, but the observation has {obs_dim}",
                circuit.input_count()
            )));
        }
        let info =
            circuit
                .outputs()
                .iter()
                .find(|o| o.name == logits)
                .ok_or_else(|| {
                    let names: Vec<&str> =
                        circuit.outputs().iter().map(|o| o.name.as_str()).collect();
                    PolicyError::Contract(format!(
                    "the circuit has no output `{logits}` (outputs: {}); pick one with {flag} NAME",
                    if names.is_empty() { "none".to_string() } else { names.join(", ") }
                ))
                })?;
        if info.len != num_actions {
            return Err(PolicyError::Contract(format!(
                "output `{logits}` has {} elements, but the action space needs {num_actions}",
                info.len
            )));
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
            broken: None,
            last_fault: None,
            norm_sum: 0.0,
            norm_n: 0,
            desc,
            shots: None,
        };
        p.set_params(&params);
        if let Some(why) = &p.broken {
            return Err(PolicyError::Circuit(format!(
                "could not bind the initial parameters: {why}"
            )));
        }
        if shots > 0 {
            if shots > MAX_TRAINING_SHOTS {
                return Err(PolicyError::Circuit(format!(
                    "shots = {shots} is more than the {MAX_TRAINING_SHOTS} outcomes per \
                     estimate training draws (each step samples shots x observables x \
                     (1 + epochs) outcomes)"
                )));
            }
            let sampler = ShotSampler::for_training(&p.circuit, shots)
                .map_err(|e| PolicyError::Circuit(e.to_string()))?;
            let mut key = ChaCha8Rng::from_seed(rng.get_seed());
            key.set_stream(SHOT_STREAM);
            // One trial estimate (its own generator, the agent's stream untouched) so a circuit
            // the sampler cannot measure fails here, with the output's name, not as NaN logits.
            let mut trial = Shots {
                sampler,
                rng: ChaCha8Rng::seed_from_u64(0),
            };
            let zeros = vec![0.0; obs_dim];
            p.circuit
                .eval(&zeros, &mut p.out)
                .and_then(|()| {
                    trial
                        .sampler
                        .outputs(&p.circuit, &mut trial.rng, &mut p.out)
                })
                .map_err(|e| {
                    PolicyError::Circuit(format!("output `{logits}` cannot be shot-estimated: {e}"))
                })?;
            p.desc = format!("{}, {shots} shots", p.desc);
            p.shots = Some(Shots {
                sampler: trial.sampler,
                rng: key,
            });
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

    /// With shots, replaces `self.out` by the shot estimates of the last evaluation; false
    /// when sampling failed (the logits are then NaN).
    fn sample(&mut self) -> bool {
        match &mut self.shots {
            None => true,
            Some(s) => match s.sampler.outputs(&self.circuit, &mut s.rng, &mut self.out) {
                Ok(()) => true,
                Err(e) => {
                    self.last_fault = Some(format!("shot estimates: {e}"));
                    false
                }
            },
        }
    }

    /// After a forward pass that returned `r`: records why it failed, or takes the shot
    /// estimates; true when `self.out` holds the outputs.
    fn evaluated(&mut self, r: Result<(), ExecError>) -> bool {
        match r {
            Ok(()) => {
                self.last_fault = None;
                self.sample()
            }
            Err(e) => {
                self.last_fault = Some(e.to_string());
                false
            }
        }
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
        self.broken = self
            .circuit
            .bind_params(params)
            .err()
            .map(|e| e.to_string());
    }
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    fn logits(&mut self, obs: &[f64], logits: &mut [f64]) {
        let ok = self.broken.is_none() && {
            let r = self.circuit.eval(obs, &mut self.out);
            self.evaluated(r)
        };
        self.read_logits(ok, logits);
    }
    fn logits_vjp(&mut self, obs: &[f64], d_logits: &[f64], grad: &mut [f64]) {
        self.set_cotangent(d_logits);
        let r = self
            .circuit
            .eval_vjp(obs, &self.cot, &mut self.out, grad, None);
        if self.broken.is_some() || r.is_err() {
            grad.iter_mut().for_each(|g| *g = f64::NAN);
        }
    }
    fn logits_for_vjp(&mut self, obs: &[f64], logits: &mut [f64]) {
        let ok = self.broken.is_none() && {
            let r = self.circuit.eval_for_vjp(obs, &mut self.out);
            self.evaluated(r)
        };
        self.read_logits(ok, logits);
    }
    fn vjp_last(&mut self, _obs: &[f64], d_logits: &[f64], grad: &mut [f64]) {
        // The reverse pass over the states `logits_for_vjp` kept (its `obs`).
        self.set_cotangent(d_logits);
        if self.broken.is_some() || self.circuit.vjp(&self.cot, grad).is_err() {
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
    fn fault(&self) -> Option<&str> {
        self.broken.as_deref().or(self.last_fault.as_deref())
    }
    fn shot_rng(&self) -> Option<&ChaCha8Rng> {
        self.shots.as_ref().map(|s| &s.rng)
    }
    fn set_shot_rng(&mut self, rng: ChaCha8Rng) {
        if let Some(s) = &mut self.shots {
            s.rng = rng;
        }
    }
}

/// Refuses an output that reads `norm()`: a chip estimates no state norm (the executor's shot
/// estimates keep it analytic, which a shot-limited policy must not rely on).
fn check_measurable(program: &Program, output: &str) -> Result<(), String> {
    use crate::ir::program::{Expr, ObservableKind};
    let Some(o) = program.outputs.iter().find(|o| o.name == output) else {
        return Ok(()); // reported by the output lookup
    };
    let mut norm = false;
    for e in &o.elements {
        crate::ir::expr::visit_leaves(e, &mut |leaf| {
            if let Expr::Observable(obs) = leaf {
                norm |= obs.kind == ObservableKind::Norm;
            }
        });
    }
    if norm {
        return Err(format!(
            "output `{output}` reads norm(), which no measurement estimates: shots > 0 needs \
             outputs of quadratures (x, p, x_phi) and photon numbers (n) only"
        ));
    }
    Ok(())
}
