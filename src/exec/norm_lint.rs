//! The `cvc check --simulate` lint (W0011): the norm the state loses to the Fock cutoff at the
//! initial parameters over a grid of inputs. It lives in `exec`, not `sema`, because it has to
//! run the circuit and the front end must not depend on the executor.

use crate::diag::Diagnostic;
use crate::exec::{Circuit, CompileOptions, ExecError};
use crate::ir::params::init_params;
use crate::ir::program::Program;
use crate::source::Span;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Median lost norm above which the lint warns: truncation rounding stays far below 1%, a
/// circuit that pushes amplitude past the cutoff goes well above it.
pub const THRESHOLD: f64 = 0.01;
/// Points per input component on the full grid.
const GRID_POINTS: usize = 5;
/// Largest full grid; past it (more than 4 input components) inputs are sampled instead.
const MAX_GRID: usize = 1024;
/// Inputs drawn uniformly from [-1, 1]^n when the full grid is too large.
const SAMPLES: usize = 256;

/// The inputs the lint evaluates: every component over `GRID_POINTS` points in [-1, 1] (the
/// range of normalised observations), or `SAMPLES` seeded uniform draws when that grid would
/// exceed `MAX_GRID` points. A program without inputs gets one empty input.
fn input_grid(n: usize, seed: u64) -> Vec<Vec<f64>> {
    let step = 2.0 / (GRID_POINTS - 1) as f64;
    let full = u32::try_from(n)
        .ok()
        .and_then(|e| GRID_POINTS.checked_pow(e))
        .filter(|&g| g <= MAX_GRID);
    match full {
        Some(g) => (0..g)
            .map(|mut k| {
                (0..n)
                    .map(|_| {
                        let i = k % GRID_POINTS;
                        k /= GRID_POINTS;
                        -1.0 + step * i as f64
                    })
                    .collect()
            })
            .collect(),
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..SAMPLES)
                .map(|_| (0..n).map(|_| 2.0 * rng.random::<f64>() - 1.0).collect())
                .collect()
        }
    }
}

/// Squared norm of the last evaluated state: `sum |psi|^2` for a ket, the trace for a density
/// matrix (row-major over ket axes then bra axes, so the diagonal has stride D + 1).
fn final_norm(c: &Circuit) -> f64 {
    let s = c.final_state();
    if c.is_mixed() {
        let d = c.cutoff().pow(c.modes() as u32);
        (0..d).map(|i| s[i * d + i].re).sum()
    } else {
        s.iter().map(|z| z.norm_sqr()).sum()
    }
}

/// Runs `program` at the params its `~ init` draws with `seed` over the input grid and warns
/// (W0011, at `span`, else the first op) when the median lost norm exceeds `THRESHOLD`.
/// The circuit is compiled as `cvc run` compiles it, under the same byte limit `max_bytes`
/// (`check --max-state-bytes`), so a circuit past it is refused here exactly as `run` refuses
/// it (E0270, with `run`'s estimate). Returns nothing when the circuit cannot be compiled or
/// run otherwise (unsupported ops, no cutoff, unbound free parameters): the other checks
/// already report those, and this lint is advice.
pub fn norm_lint(
    program: &Program,
    seed: u64,
    span: Option<Span>,
    max_bytes: u64,
) -> Vec<Diagnostic> {
    let Some(span) = span.or_else(|| program.ops.first().map(|o| o.span)) else {
        return Vec::new();
    };
    let opts = CompileOptions {
        max_bytes: usize::try_from(max_bytes).unwrap_or(usize::MAX),
        ..CompileOptions::default()
    };
    let mut c = match Circuit::compile(program, &opts) {
        Ok(c) => c,
        Err(e @ ExecError::TooLarge { .. }) => {
            return vec![Diagnostic::error("E0270", e.to_string())
                .with_primary(span, "cutoff set here")
                .with_help("lower `cutoff_dim`, or raise the limit with `--max-state-bytes`")]
        }
        Err(_) => return Vec::new(),
    };
    // Free `{parameters}` have no initial value to simulate at.
    if !c.free_names().is_empty() || c.bind_params(&init_params(program, seed)).is_err() {
        return Vec::new();
    }
    let mut out = vec![0.0; c.output_len()];
    let inputs = input_grid(c.input_count(), seed);
    let mut lost = Vec::with_capacity(inputs.len());
    for x in &inputs {
        if c.eval(x, &mut out).is_err() {
            return Vec::new();
        }
        lost.push(1.0 - final_norm(&c));
    }
    // A non-finite norm means the numbers, not the cutoff, went wrong: no claim to make.
    if lost.iter().any(|l| !l.is_finite()) {
        return Vec::new();
    }
    lost.sort_by(f64::total_cmp);
    let n = lost.len();
    let median = if n % 2 == 1 {
        lost[n / 2]
    } else {
        0.5 * (lost[n / 2 - 1] + lost[n / 2])
    };
    if median <= THRESHOLD {
        return Vec::new();
    }
    let max = lost[n - 1];
    let cutoff = c.cutoff();
    let message = if c.input_count() == 0 {
        format!(
            "at the initial parameters the state loses {:.1}% of its norm to the cutoff {cutoff}",
            100.0 * median
        )
    } else {
        format!(
            "at the initial parameters the state loses a median {:.1}% (max {:.1}%) of its norm \
             to the cutoff {cutoff} over {n} inputs",
            100.0 * median,
            100.0 * max
        )
    };
    let how = if c.input_count() == 0 {
        String::new()
    } else if GRID_POINTS.checked_pow(c.input_count() as u32) != Some(n) {
        format!(
            "; inputs: {n} uniform draws from [-1, 1]^{}",
            c.input_count()
        )
    } else {
        format!("; inputs: each component over {GRID_POINTS} points in [-1, 1]")
    };
    vec![Diagnostic::warning("W0011", message)
        .with_primary(span, "amplitude above this cutoff is lost")
        .with_note(format!(
            "params drawn from their `~ init` with --init-seed {seed}{how}"
        ))
        .with_help(
            "raise cutoff_dim, or keep displacements/squeezing small (the L2 penalty alpha \
             does that in training)",
        )]
}

#[cfg(test)]
mod tests {
    use super::input_grid;

    #[test]
    fn grid_is_full_up_to_1024_points_then_sampled() {
        let g = input_grid(2, 0);
        assert_eq!(g.len(), 25);
        assert_eq!(g[0], vec![-1.0, -1.0]);
        assert_eq!(g[24], vec![1.0, 1.0]);
        assert_eq!(input_grid(4, 0).len(), 625);
        let s = input_grid(5, 0);
        assert_eq!(s.len(), 256);
        assert!(s.iter().flatten().all(|v| (-1.0..=1.0).contains(v)));
        assert_eq!(input_grid(0, 0), vec![Vec::<f64>::new()]);
    }
}
