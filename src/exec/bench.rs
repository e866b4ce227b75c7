//! The timings behind `cvc bench`: a compiled circuit's forward pass (input-dependent gates
//! rebuilt for a fresh input each call), forward + gradient (VJP of every output with a fixed
//! cotangent) and a batch of forward + gradients, with params bound from their `~ init`,
//! summarised over samples (median, min, p10, p90, max; microseconds per call).

use crate::exec::run::RunError;
use crate::exec::{Circuit, CompileOptions};
use crate::ir::params::init_params;
use crate::ir::program::Program;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Overrides the program's `cutoff_dim`.
    pub cutoff: Option<usize>,
    /// Inputs per batched forward + gradient.
    pub batch: usize,
    /// Timed samples per figure.
    pub samples: usize,
    /// Seed of the params (`~ init`) and of the random inputs.
    pub seed: u64,
    /// Refuse circuits whose buffers exceed this many bytes.
    pub max_bytes: usize,
    /// Minimum wall time of one sample: a sample repeats the call until it lasts this long, so
    /// the clock's resolution and overhead do not dominate small circuits.
    pub min_sample_us: f64,
    /// `--operators sf|exact` ([`crate::exec::Operators`]).
    pub operators: crate::exec::Operators,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            cutoff: None,
            batch: 8,
            samples: 50,
            seed: 0,
            max_bytes: 1 << 30,
            min_sample_us: 200.0,
            operators: crate::exec::Operators::Sf,
        }
    }
}

/// Summary of one figure's samples, in microseconds per call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub p10: f64,
    pub p90: f64,
    pub max: f64,
}

impl Spread {
    /// Nearest-rank quantiles of `v` (sorted here); `v` must not be empty.
    fn of(v: &mut [f64]) -> Spread {
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        Spread {
            median: q(0.5),
            min: v[0],
            p10: q(0.1),
            p90: q(0.9),
            max: v[v.len() - 1],
        }
    }
}

/// The measured figures.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    pub modes: usize,
    pub cutoff: usize,
    pub params: usize,
    pub inputs: usize,
    pub outputs: usize,
    pub mixed: bool,
    pub batch: usize,
    pub samples: usize,
    /// Forward (eval), microseconds per call.
    pub forward: Spread,
    /// Forward + VJP, microseconds per call.
    pub grad: Spread,
    /// Forward + VJP of `batch` inputs, microseconds per whole batch.
    pub batch_grad: Spread,
}

/// Times `f` (called with the sample index) `samples` times, each sample repeating it
/// `reps` times; microseconds per call.
fn time_samples(
    samples: usize,
    reps: usize,
    mut f: impl FnMut(usize) -> Result<(), RunError>,
) -> Result<Spread, RunError> {
    let mut v = Vec::with_capacity(samples);
    for i in 0..samples {
        let t = Instant::now();
        for r in 0..reps {
            f(i * reps + r)?;
        }
        v.push(t.elapsed().as_secs_f64() * 1e6 / reps as f64);
    }
    Ok(Spread::of(&mut v))
}

/// Repetitions so one sample of `f` lasts at least `min_us` (from one warm-up call, at most
/// 10 000).
fn calibrate(
    min_us: f64,
    mut f: impl FnMut(usize) -> Result<(), RunError>,
) -> Result<usize, RunError> {
    f(0)?;
    let t = Instant::now();
    f(1)?;
    let one = t.elapsed().as_secs_f64() * 1e6;
    Ok(((min_us / one.max(1e-3)).ceil() as usize).clamp(1, 10_000))
}

/// Compiles `program`, binds params from their `~ init` (seeded) and measures the three
/// figures. Inputs are drawn uniformly from (-1, 1), a fresh one per call (a pool of
/// `samples + 1` inputs cycled); the cotangent is 1 for every output.
pub fn bench_program(program: &Program, opts: &BenchOptions) -> Result<BenchReport, RunError> {
    if opts.samples == 0 {
        return Err(RunError::Usage("--samples must be at least 1".to_string()));
    }
    if opts.batch == 0 {
        return Err(RunError::Usage("--batch must be at least 1".to_string()));
    }
    let copts = CompileOptions {
        cutoff: opts.cutoff,
        max_bytes: opts.max_bytes,
        operators: opts.operators,
        ..CompileOptions::default()
    };
    let mut circ = Circuit::compile(program, &copts)?;
    if !circ.free_names().is_empty() {
        return Err(RunError::Usage(format!(
            "free parameters ({}) have no values to bench with",
            circ.free_names().join(", ")
        )));
    }
    let theta = init_params(program, opts.seed);
    circ.bind_params(&theta)?;
    let (ni, no, np) = (circ.input_count(), circ.output_len(), circ.param_count());

    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x0062_656e_6368);
    let pool = opts.samples + 1;
    let pool_in: Vec<f64> = (0..pool * ni * opts.batch)
        .map(|_| 2.0 * rng.random::<f64>() - 1.0)
        .collect();
    let input = |k: usize| {
        let i = k % pool;
        &pool_in[i * ni..(i + 1) * ni]
    };
    let batch_in = |k: usize| {
        let i = k % pool;
        let w = ni * opts.batch;
        &pool_in[i * w..(i + 1) * w]
    };
    let mut out = vec![0.0; no];
    let cot = vec![1.0; no];
    let cots = vec![1.0; no * opts.batch];
    let mut outs = vec![0.0; no * opts.batch];
    let mut grad = vec![0.0; np];

    let mut fwd = |k: usize| -> Result<(), RunError> { Ok(circ.eval(input(k), &mut out)?) };
    let reps = calibrate(opts.min_sample_us, &mut fwd)?;
    let forward = time_samples(opts.samples, reps, &mut fwd)?;

    let mut vjp = |k: usize| -> Result<(), RunError> {
        Ok(circ.eval_vjp(input(k), &cot, &mut out, &mut grad, None)?)
    };
    let reps = calibrate(opts.min_sample_us, &mut vjp)?;
    let grad_s = time_samples(opts.samples, reps, &mut vjp)?;

    let mut bvjp = |k: usize| -> Result<(), RunError> {
        Ok(circ.eval_vjp_batch(batch_in(k), &cots, &mut outs, &mut grad, None)?)
    };
    let reps = calibrate(opts.min_sample_us, &mut bvjp)?;
    let batch_grad = time_samples(opts.samples, reps, &mut bvjp)?;

    Ok(BenchReport {
        modes: circ.modes(),
        cutoff: circ.cutoff(),
        params: np,
        inputs: ni,
        outputs: no,
        mixed: circ.is_mixed(),
        batch: opts.batch,
        samples: opts.samples,
        forward,
        grad: grad_s,
        batch_grad,
    })
}

#[cfg(test)]
mod tests {
    use super::Spread;

    #[test]
    fn spread_quantiles_by_nearest_rank() {
        let mut v: Vec<f64> = (0..11).rev().map(f64::from).collect();
        let s = Spread::of(&mut v);
        assert_eq!(
            (s.min, s.p10, s.median, s.p90, s.max),
            (0.0, 1.0, 5.0, 9.0, 10.0)
        );
    }
}
