//! `cvc run --shots`: finite-shot estimates agree with the exact expectations within their
//! statistical error, are repeatable for one seed and differ between seeds.

use cvc::exec::run::{run_program, RunOptions, RunReport};

/// A displaced mode 0 and a squeezed mode 1 (pure), or the same after a loss channel (mixed).
fn program(lossy: bool) -> cvc::ir::program::Program {
    let loss = if lossy { "LossChannel(0.7) | 0\n" } else { "" };
    let src = format!(
        "name shots\nversion 1.0\ntarget fock (cutoff_dim=20)\n\
         Coherent(0.8, 0.3) | 0\nSgate(0.2) | 1\n{loss}\
         output xs = [mean(X(0)), var(X(0)), mean(N(0)), mean(P(1)), var(P(1)), mean(Quad(0, 0.4))]\n"
    );
    let c = cvc::check_source("shots.cv", &src, &cvc::Options::default());
    match c.program {
        Some(p) => p,
        None => panic!("does not compile: {:?}", c.diagnostics),
    }
}

fn run(lossy: bool, shots: Option<usize>, seed: u64) -> RunReport {
    let opts = RunOptions {
        shots,
        shot_seed: seed,
        ..RunOptions::default()
    };
    match run_program(&program(lossy), &opts) {
        Ok(r) => r,
        Err(e) => panic!("run: {e}"),
    }
}

#[test]
fn shot_estimates_match_exact_values_within_their_error() {
    let n = 40_000usize;
    for lossy in [false, true] {
        let exact = run(lossy, None, 0);
        let est = run(lossy, Some(n), 11);
        assert_eq!(est.shots, Some(n));
        let (e, s) = (&exact.outputs[0].1, &est.outputs[0].1);
        // Standard errors: mean sqrt(var / N); variance of Gaussian outcomes var sqrt(2 / N);
        // photon counts of a (lossy) coherent state are Poisson: var(n) = <n>.
        let se = [
            (e[1] / n as f64).sqrt(),
            e[1] * (2.0 / n as f64).sqrt(),
            (e[2] / n as f64).sqrt(),
            (e[4] / n as f64).sqrt(),
            e[4] * (2.0 / n as f64).sqrt(),
            (1.0 / n as f64).sqrt(),
        ];
        for i in 0..6 {
            assert!(
                (s[i] - e[i]).abs() < 5.0 * se[i] + 1e-9,
                "lossy {lossy} slot {i}: {} vs exact {} (se {})",
                s[i],
                e[i],
                se[i]
            );
        }
        // Mode statistics are estimated too.
        let (me, ms) = (&exact.modes[0], &est.modes[0]);
        assert!((me.x - ms.x).abs() < 5.0 * (me.var_x / n as f64).sqrt());
        assert!((me.n - ms.n).abs() < 5.0 * (me.n / n as f64).sqrt());
        // The norm is not measurable and stays exact.
        assert_eq!(exact.norm, est.norm);
    }
}

#[test]
fn shots_are_repeatable_per_seed() {
    let a = run(false, Some(500), 7);
    let b = run(false, Some(500), 7);
    let c = run(false, Some(500), 8);
    assert_eq!(a.outputs, b.outputs);
    assert_ne!(a.outputs, c.outputs);
    let exact = run(false, None, 7);
    assert_ne!(a.outputs, exact.outputs);
}

#[test]
fn too_few_shots_are_refused() {
    let opts = RunOptions {
        shots: Some(1),
        ..RunOptions::default()
    };
    let e = match run_program(&program(false), &opts) {
        Ok(_) => panic!("one shot accepted"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("at least 2 shots"), "{e}");
}
