//! The `PolicyModel` trait (classical MLPs and photonic circuits plug in through it) and the
//! softmax / categorical helpers the trainer uses on its logits.

use rand_chacha::ChaCha8Rng;

/// A differentiable map from an observation to the policy's outputs: action logits
/// (`Pr(a) = softmax(logits)`) or a Gaussian's mean; `num_actions` is their count.
///
/// Object safe: the trainer holds a `Box<dyn PolicyModel>`. Methods take `&mut self` so that
/// implementations keep scratch buffers (hot loops allocate nothing) and circuits can cache.
pub trait PolicyModel: Send {
    /// Number of trainable parameters.
    fn num_params(&self) -> usize;
    /// Current parameters (flat).
    fn params(&self) -> &[f64];
    /// Replace all parameters; a circuit rebuilds its bound gates here.
    /// `params.len()` must equal `num_params()`.
    fn set_params(&mut self, params: &[f64]);
    /// Number of discrete actions (length of the logits).
    fn num_actions(&self) -> usize;
    /// Write the logits for `obs` into `logits` (length `num_actions`).
    fn logits(&mut self, obs: &[f64], logits: &mut [f64]);
    /// [`PolicyModel::logits`] for a batch: observations row after row in `obs` (a multiple
    /// of the observation length), outputs row after row in `logits`. The default evaluates
    /// row by row; the numbers are those of single calls either way.
    fn logits_batch(&mut self, obs: &[f64], logits: &mut [f64]) {
        let n = self.num_actions();
        if n == 0 {
            return;
        }
        let rows = logits.len() / n;
        if rows == 0 {
            return;
        }
        let od = obs.len() / rows;
        for (x, z) in obs.chunks_exact(od.max(1)).zip(logits.chunks_exact_mut(n)) {
            self.logits(x, z);
        }
    }
    /// Vector-Jacobian product: `grad += d(sum_a d_logits[a] * logits[a]) / d params`.
    fn logits_vjp(&mut self, obs: &[f64], d_logits: &[f64], grad: &mut [f64]);
    /// [`PolicyModel::logits`] for a sample whose gradient follows at once
    /// ([`PolicyModel::vjp_last`]): a model that can keep its forward pass (a circuit's kept
    /// states) keeps it. The default is `logits`.
    fn logits_for_vjp(&mut self, obs: &[f64], logits: &mut [f64]) {
        self.logits(obs, logits)
    }
    /// [`PolicyModel::logits_vjp`] at `obs`, the observation of the last `logits_for_vjp`
    /// call, reusing that forward pass where the model kept it (the same numbers either way).
    /// The default recomputes.
    fn vjp_last(&mut self, obs: &[f64], d_logits: &[f64], grad: &mut [f64]) {
        self.logits_vjp(obs, d_logits, grad)
    }
    /// Which parameters the L2 penalty (alpha) applies to: active-gate magnitudes for circuits.
    /// Fixed for the life of the model (the trainer reads it once).
    fn l2_mask(&self) -> Vec<bool>;
    /// Mean squared norm of the truncated state over the `logits` calls since the last call
    /// of this method (then reset); `None` for models without a state (MLPs).
    fn mean_state_norm(&mut self) -> Option<f64> {
        None
    }
    /// Short description for logs, e.g. `mlp:8`.
    fn describe(&self) -> String;
    /// Why the last evaluation gave no outputs (NaN logits), where the model knows: a
    /// circuit names the gate argument outside its domain. `None` for models that cannot fail.
    fn fault(&self) -> Option<&str> {
        None
    }
    /// The generator of a shot-limited model's measurement outcomes (checkpointed so a
    /// resumed run draws the same outcomes); `None` for models with exact outputs.
    fn shot_rng(&self) -> Option<&ChaCha8Rng> {
        None
    }
    /// Restores the generator [`PolicyModel::shot_rng`] returned (ignored without shots).
    fn set_shot_rng(&mut self, _rng: ChaCha8Rng) {}
}

/// The first row of `outputs` (rows of `out_len`, evaluated by `model` on the rows of `obs`,
/// each `obs_len` long) holding a non-finite value, and why: the model's own fault where it
/// knows one (a gate argument outside its domain), else the value and its observation. `None`
/// when every value is finite. The trainer and `cvc eval` stop on it.
pub fn non_finite_output(
    model: &dyn PolicyModel,
    outputs: &[f64],
    out_len: usize,
    obs: &[f64],
    obs_len: usize,
) -> Option<(usize, String)> {
    let k = outputs.iter().position(|z| !z.is_finite())?;
    let (row, o) = (k / out_len.max(1), k % out_len.max(1));
    let why = match model.fault() {
        Some(f) => format!("the policy cannot be evaluated: {f}"),
        None => format!(
            "the policy's output {o} is {} for the observation {:?}",
            outputs[k],
            &obs[row * obs_len..(row + 1) * obs_len]
        ),
    };
    Some((row, why))
}

/// `logits / tau` around another policy.
pub struct Tempered {
    inner: Box<dyn PolicyModel>,
    tau: f64,
    scratch: Vec<f64>,
}

impl Tempered {
    pub fn new(inner: Box<dyn PolicyModel>, tau: f64) -> Self {
        let n = inner.num_actions();
        Tempered {
            inner,
            tau,
            scratch: Vec::with_capacity(n),
        }
    }
}

impl PolicyModel for Tempered {
    fn num_params(&self) -> usize {
        self.inner.num_params()
    }
    fn params(&self) -> &[f64] {
        self.inner.params()
    }
    fn set_params(&mut self, params: &[f64]) {
        self.inner.set_params(params)
    }
    fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }
    fn logits(&mut self, obs: &[f64], logits: &mut [f64]) {
        self.inner.logits(obs, logits);
        logits.iter_mut().for_each(|z| *z /= self.tau);
    }
    fn logits_vjp(&mut self, obs: &[f64], d: &[f64], grad: &mut [f64]) {
        // z = raw / tau: scale the cotangent by 1/tau (scratch reused, no allocation once sized).
        self.scratch.clear();
        self.scratch.extend(d.iter().map(|x| x / self.tau));
        self.inner.logits_vjp(obs, &self.scratch, grad);
    }
    fn logits_for_vjp(&mut self, obs: &[f64], logits: &mut [f64]) {
        self.inner.logits_for_vjp(obs, logits);
        logits.iter_mut().for_each(|z| *z /= self.tau);
    }
    fn vjp_last(&mut self, obs: &[f64], d: &[f64], grad: &mut [f64]) {
        self.scratch.clear();
        self.scratch.extend(d.iter().map(|x| x / self.tau));
        self.inner.vjp_last(obs, &self.scratch, grad);
    }
    fn l2_mask(&self) -> Vec<bool> {
        self.inner.l2_mask()
    }
    fn mean_state_norm(&mut self) -> Option<f64> {
        self.inner.mean_state_norm()
    }
    fn describe(&self) -> String {
        format!("{}/tau={}", self.inner.describe(), self.tau)
    }
    fn fault(&self) -> Option<&str> {
        self.inner.fault()
    }
    fn shot_rng(&self) -> Option<&ChaCha8Rng> {
        self.inner.shot_rng()
    }
    fn set_shot_rng(&mut self, rng: ChaCha8Rng) {
        self.inner.set_shot_rng(rng)
    }
}

/// Numerically stable softmax: `probs = exp(z - max z) / sum`. `probs.len() == z.len()`.
pub fn softmax(z: &[f64], probs: &mut [f64]) {
    let m = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut s = 0.0;
    for (p, &zi) in probs.iter_mut().zip(z) {
        *p = (zi - m).exp();
        s += *p;
    }
    for p in probs.iter_mut() {
        *p /= s;
    }
}

/// Log-softmax: `z - logsumexp(z)`.
pub fn log_softmax(z: &[f64], logp: &mut [f64]) {
    let m = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let lse = m + z.iter().map(|&zi| (zi - m).exp()).sum::<f64>().ln();
    for (l, &zi) in logp.iter_mut().zip(z) {
        *l = zi - lse;
    }
}

/// Sample from a categorical distribution with inverse-CDF on a uniform `u` in [0, 1).
/// Returns the last action if rounding leaves `u` above the cumulative sum.
pub fn sample_categorical(probs: &[f64], u: f64) -> usize {
    let mut c = 0.0;
    for (i, &p) in probs.iter().enumerate() {
        c += p;
        if u < c {
            return i;
        }
    }
    probs.len().saturating_sub(1)
}

/// Index of the largest probability (first on ties).
pub fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// Entropy `-sum p log p` given probabilities and their logs.
pub fn entropy(probs: &[f64], logp: &[f64]) -> f64 {
    -probs.iter().zip(logp).map(|(p, l)| p * l).sum::<f64>()
}

/// Exact categorical `KL(p || q) = sum p (log p - log q)` from log-probabilities.
pub fn kl_categorical(logp: &[f64], logq: &[f64]) -> f64 {
    logp.iter()
        .zip(logq)
        .map(|(&lp, &lq)| lp.exp() * (lp - lq))
        .sum()
}
