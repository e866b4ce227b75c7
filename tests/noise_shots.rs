//! Shot-limited training: the gradient estimator's bias shrinking with the shot count, a
//! lossy shot-limited agent repeatable, independent of --jobs and resumable, bad settings.

use cvc::rl::checkpoint;
use cvc::rl::circuit_policy::compile_source;
use cvc::rl::config::Config;
use cvc::rl::log::CSV_HEADER;
use cvc::rl::shot_bias::gradient_bias;
use cvc::rl::train::{self, NoProgress, RunOptions};
use std::path::{Path, PathBuf};

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cvc-noise-shots-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn shot_gradient_approaches_the_exact_gradient_as_shots_grow() {
    // A circuit that loses no norm to its cutoff (a shot estimate converges to <O> / Tr rho).
    let text = include_str!("fixtures/shots/bias_policy.cv");
    let program = compile_source("bias_policy.cv", text).expect("compiles");
    let obs = [0.3, -0.8];
    let shots = [10, 100, 1000, 10000];
    let (g, rows) = gradient_bias(&program, None, &obs, 0, 3, &shots, 400).expect("runs");
    // The exact gradient itself against central differences of log softmax(z)[0].
    let fd = finite_difference_gradient(&program, &obs, 0, 3);
    for (i, (a, b)) in g.iter().zip(&fd).enumerate() {
        assert!((a - b).abs() < 1e-6, "d log pi / d theta[{i}]: {a} vs {b}");
    }
    for r in &rows {
        eprintln!(
            "shots {:>6}: error {:.3e}, standard error {:.3e}",
            r.shots, r.error, r.std_error
        );
    }
    // Shot noise alone scales like 1/sqrt(N): the standard error times sqrt(N) stays put.
    let scaled: Vec<f64> = rows
        .iter()
        .map(|r| r.std_error * (r.shots as f64).sqrt())
        .collect();
    let (lo, hi) = scaled
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
    assert!(hi < 1.6 * lo, "std error x sqrt(N) spread: {scaled:?}");
    // The error of the mean falls with N (31x expected from 10 to 10000 shots) ...
    let (first, last) = (&rows[0], &rows[3]);
    assert!(
        last.error < first.error / 8.0,
        "error at 10000 shots {} vs 10 shots {}",
        last.error,
        first.error
    );
    // ... and at 10000 shots no bias shows above 3 standard errors (the O(1/N) bias is then
    // well below the noise of 400 repetitions).
    assert!(
        last.error < 3.0 * last.std_error,
        "error {} vs standard error {}",
        last.error,
        last.std_error
    );
    assert!(last.error < 0.05 * last.exact_norm);
}

/// `d log softmax(z(theta))[a] / d theta` by central differences of the exact policy.
fn finite_difference_gradient(
    program: &cvc::ir::program::Program,
    obs: &[f64],
    action: usize,
    seed: u64,
) -> Vec<f64> {
    use cvc::rl::circuit_policy::CircuitPolicy;
    use cvc::rl::policy::{log_softmax, PolicyModel};
    use rand_chacha::rand_core::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let ops = cvc::exec::Operators::parse("sf").expect("sf");
    let mut p = CircuitPolicy::new(program, "logits", "--logits", None, ops, 2, 2, 0, &mut rng)
        .expect("policy");
    let theta = p.params().to_vec();
    let mut f = |t: &[f64]| {
        p.set_params(t);
        let (mut z, mut l) = ([0.0; 2], [0.0; 2]);
        p.logits(obs, &mut z);
        log_softmax(&z, &mut l);
        l[action]
    };
    let h = 1e-5;
    (0..theta.len())
        .map(|i| {
            let mut t = theta.clone();
            t[i] = theta[i] + h;
            let up = f(&t);
            t[i] = theta[i] - h;
            (up - f(&t)) / (2.0 * h)
        })
        .collect()
}

/// A lossy (detector efficiency 0.9), shot-limited (100 shots) circuit agent.
fn shot_cfg(episodes: usize) -> Config {
    let mut cfg = Config {
        agents: 2,
        episodes,
        seed: 11,
        cutoff: 8,
        checkpoint_every: 10,
        ..Config::default()
    };
    cfg.noise.detector_efficiency = 0.9;
    cfg.noise.shots = 100;
    cfg
}

fn csv_rows(run: &Path, agent: usize) -> Vec<String> {
    let text =
        std::fs::read_to_string(train::agent_dir(run, agent).join("episodes.csv")).expect("csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(CSV_HEADER));
    // Without the timing columns (wall_s, cpu_s).
    lines
        .map(|l| l.split(',').take(10).collect::<Vec<_>>().join(","))
        .collect()
}

fn final_state(run: &Path, agent: usize) -> checkpoint::AgentState {
    checkpoint::load(&train::agent_dir(run, agent).join("checkpoint.json")).expect("checkpoint")
}

fn assert_same_run(a: &Path, b: &Path) {
    for i in 0..2 {
        assert_eq!(csv_rows(a, i), csv_rows(b, i), "agent {i} CSV");
        let (sa, sb) = (final_state(a, i), final_state(b, i));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&sa.actor_params), bits(&sb.actor_params), "agent {i}");
        assert_eq!(sa.rng, sb.rng);
        assert!(sa.shot_rng.is_some(), "the shot generator is checkpointed");
        assert_eq!(sa.shot_rng, sb.shot_rng, "agent {i} shot generator");
    }
}

#[test]
fn lossy_shot_limited_agent_is_repeatable_independent_of_jobs_and_resumable() {
    let cfg = shot_cfg(20);
    let jobs = |n| RunOptions {
        jobs: n,
        ..RunOptions::default()
    };
    let (a, b, c, d) = (tmpdir("a"), tmpdir("b"), tmpdir("c"), tmpdir("d"));
    train::train(&cfg, &a, &jobs(1), &NoProgress).expect("run");
    train::train(&cfg, &b, &jobs(2), &NoProgress).expect("run");
    train::train(&cfg, &c, &jobs(1), &NoProgress).expect("run");
    assert_same_run(&a, &b);
    assert_same_run(&a, &c);
    assert_eq!(csv_rows(&a, 0).len(), 20);
    // 10 episodes, then resumed to 20: the straight run, bit for bit.
    train::train(&shot_cfg(10), &d, &jobs(2), &NoProgress).expect("run");
    assert_eq!(final_state(&d, 0).episode, 10);
    train::resume(&cfg, &d, &jobs(1), &NoProgress).expect("resume");
    assert_same_run(&a, &d);
    // The shots are in the loop: the exact-expectation agent plays differently.
    let e = tmpdir("e");
    let mut exact = cfg.clone();
    exact.noise.shots = 0;
    train::train(&exact, &e, &jobs(2), &NoProgress).expect("run");
    assert_ne!(csv_rows(&a, 0), csv_rows(&e, 0));
    assert!(final_state(&e, 0).shot_rng.is_none());
    for dir in [a, b, c, d, e] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

fn train_error(cfg: &Config, tag: &str) -> String {
    let dir = tmpdir(tag);
    let e = train::train(cfg, &dir, &RunOptions::default(), &NoProgress)
        .map(|_| ())
        .expect_err("refused");
    let _ = std::fs::remove_dir_all(dir);
    e.to_string()
}

#[test]
fn bad_shot_settings_are_refused_clearly() {
    let mut one = shot_cfg(1);
    one.noise.shots = 1;
    let e = train_error(&one, "one");
    assert!(e.contains("shots = 1"), "{e}");

    let mut huge = shot_cfg(1);
    huge.noise.shots = 1_000_000_000;
    let e = train_error(&huge, "huge");
    assert!(
        e.contains("shots = 1000000000") && e.contains("1000000"),
        "{e}"
    );

    let mut mlp = shot_cfg(1);
    mlp.policy = "mlp:8".into();
    let e = train_error(&mlp, "mlp");
    assert!(e.contains("policy `mlp:8`"), "{e}");

    // An output that reads norm(): no measurement estimates it.
    let dir = tmpdir("normcv");
    std::fs::create_dir_all(&dir).expect("dir");
    let cv = dir.join("norm_logits.cv");
    std::fs::write(
        &cv,
        "name norm_logits\nversion 1.0\ntarget fock (cutoff_dim=6)\ninput s[2]\nparam th[1] ~ normal(0.0, 0.1)\n\
         Dgate(th[0], 0) | 0\nDgate(s[0], 0) | 0\n\
         output logits = [mean(X(0)), norm()]\n",
    )
    .expect("write");
    let mut norm = shot_cfg(1);
    norm.circuit = cv.display().to_string();
    let e = train_error(&norm, "norm");
    assert!(e.contains("output `logits` reads norm()"), "{e}");
    // The same circuit trains with exact expectations.
    norm.noise.shots = 0;
    norm.noise.detector_efficiency = 1.0;
    let ok = tmpdir("norm-exact");
    train::train(&norm, &ok, &RunOptions::default(), &NoProgress).expect("exact run");
    for d in [dir, ok] {
        let _ = std::fs::remove_dir_all(d);
    }
}
