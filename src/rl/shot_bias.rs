//! The shot-limited policy gradient's bias against the exact one: the experiment behind the
//! table in docs/noise.md (`cargo run --release --example shot_bias`) and its test.
//!
//! A shot estimate converges to `<O> / Tr rho` (outcomes come from the normalised truncated
//! state), the exact policy reports `<O>`: the experiment needs a circuit whose state stays
//! inside its cutoff (`tests/fixtures/shots/bias_policy.cv`), or it measures truncation.
//!
//! For one observation `s`, action `a` and advantage 1 the exact per-sample policy gradient
//! is `g = J^T (e_a - softmax(z))` (`z` the circuit's logits, `J = dz/dtheta`, the gradient of
//! `log pi(a|s)`). The shot estimator is `g_N = J^T (e_a - softmax(z_N))` with `z_N` the
//! N-shot estimate of `z` and `J` the exact Jacobian: what [`super::circuit_policy`] feeds the
//! PPO update. `softmax` is not linear, so `E[g_N] != g`: by a second-order expansion the bias
//! is `J^T E[H dz dz] / 2 = O(1/N)` (`H` the softmax's second derivative, `dz = z_N - z` of
//! covariance `Sigma / N`), while the standard error of a mean over `R` repetitions is
//! `O(1/sqrt(N R))`.

use super::circuit_policy::{CircuitPolicy, PolicyError};
use super::policy::{softmax, PolicyModel};
use crate::exec::Operators;
use crate::ir::program::Program;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The estimator at one shot count, over `reps` repetitions.
#[derive(Clone, Debug, PartialEq)]
pub struct BiasRow {
    pub shots: usize,
    pub reps: usize,
    /// `|mean_r g_N - g|` (Euclidean norm over the parameters).
    pub error: f64,
    /// The standard error of that mean, `sqrt(sum_i var_i / reps)` (the error expected
    /// from noise alone, with no bias).
    pub std_error: f64,
    /// `|g|`, for scale.
    pub exact_norm: f64,
}

/// The per-sample gradient `J^T (e_a - softmax(z))` of `policy` at `obs`, with `z` what the
/// policy reports (exact or shot estimates).
fn sample_gradient(policy: &mut CircuitPolicy, obs: &[f64], action: usize, grad: &mut [f64]) {
    let n = policy.num_actions();
    let mut z = vec![0.0; n];
    policy.logits_for_vjp(obs, &mut z);
    let mut p = vec![0.0; n];
    softmax(&z, &mut p);
    let d: Vec<f64> = (0..n)
        .map(|k| f64::from(u8::from(k == action)) - p[k])
        .collect();
    grad.iter_mut().for_each(|g| *g = 0.0);
    policy.vjp_last(obs, &d, grad);
}

/// The experiment: `program`'s output `logits` at `cutoff` (`None`: the file's), parameters drawn from their
/// `~ init` with seed `init_seed`, the exact gradient at (`obs`, `action`) against the mean of
/// `reps` shot estimates for each count in `shots` (outcomes from the policy's own stream,
/// seeded by `init_seed`). Returns the exact gradient and one row per count.
pub fn gradient_bias(
    program: &Program,
    cutoff: Option<usize>,
    obs: &[f64],
    action: usize,
    init_seed: u64,
    shots: &[usize],
    reps: usize,
) -> Result<(Vec<f64>, Vec<BiasRow>), String> {
    let build = |n: usize| {
        let mut rng = ChaCha8Rng::seed_from_u64(init_seed);
        CircuitPolicy::new(
            program,
            "logits",
            "--logits",
            cutoff,
            Operators::parse("sf")
                .ok_or_else(|| PolicyError::Circuit("no `sf` operators".into()))?,
            obs.len(),
            2,
            n,
            &mut rng,
        )
    };
    let mut exact = build(0)?;
    let np = exact.num_params();
    let mut g = vec![0.0; np];
    sample_gradient(&mut exact, obs, action, &mut g);
    let exact_norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut rows = Vec::with_capacity(shots.len());
    let mut gr = vec![0.0; np];
    for &n in shots {
        let mut p = build(n)?;
        let (mut sum, mut sq) = (vec![0.0; np], vec![0.0; np]);
        for _ in 0..reps {
            sample_gradient(&mut p, obs, action, &mut gr);
            for ((s, q), x) in sum.iter_mut().zip(sq.iter_mut()).zip(&gr) {
                *s += x;
                *q += x * x;
            }
        }
        let r = reps as f64;
        let mut err2 = 0.0;
        let mut var_sum = 0.0;
        for ((s, q), gi) in sum.iter().zip(&sq).zip(&g) {
            let mean = s / r;
            err2 += (mean - gi) * (mean - gi);
            // Unbiased sample variance of one repetition's gradient component.
            var_sum += (q - r * mean * mean).max(0.0) / (r - 1.0);
        }
        rows.push(BiasRow {
            shots: n,
            reps,
            error: err2.sqrt(),
            std_error: (var_sum / r).sqrt(),
            exact_norm,
        });
    }
    Ok((g, rows))
}
