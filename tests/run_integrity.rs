//! Run-directory integrity: exclusive and atomic run directories, resume and eval on the run's
//! own circuit (hash-checked), the one parameter file training writes and `run --params` reads,
//! garbled logs refused on resume, every setting validated before anything is written, and
//! the memory guard on the transition buffers.

use cvc::exec::run::{run_program, RunOptions as ExecRunOptions};
use cvc::ir::params::params_from_json;
use cvc::rl::checkpoint;
use cvc::rl::circuit_policy::{compile_source, DEFAULT_CIRCUIT};
use cvc::rl::config::Config;
use cvc::rl::train::{self, NoProgress, RunOptions, TrainError};
use std::path::{Path, PathBuf};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cvc-integrity-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The embedded re-uploading circuit at a small cutoff (a run of a few episodes takes well
/// under a second), trained from the circuit file `circuit`.
fn photonic(circuit: &Path, episodes: usize) -> Config {
    Config {
        policy: "circuit".into(),
        circuit: circuit.display().to_string(),
        cutoff: 6,
        agents: 1,
        episodes,
        seed: 42,
        checkpoint_every: 2,
        ..Config::default()
    }
}

fn mlp(episodes: usize) -> Config {
    Config {
        policy: "mlp:8".into(),
        agents: 1,
        episodes,
        seed: 7,
        checkpoint_every: 2,
        ..Config::default()
    }
}

fn kill_after(n: usize) -> RunOptions {
    RunOptions {
        interrupt_after: Some(n),
        ..RunOptions::default()
    }
}

fn ckpt(run: &Path) -> PathBuf {
    train::agent_dir(run, 0).join("checkpoint.json")
}

fn csv(run: &Path) -> String {
    std::fs::read_to_string(train::agent_dir(run, 0).join("episodes.csv")).expect("csv")
}

/// The CSV without its timing columns (wall_s, cpu_s).
fn csv_results(run: &Path) -> Vec<String> {
    csv(run)
        .lines()
        .map(|l| l.split(',').take(10).collect::<Vec<_>>().join(","))
        .collect()
}

#[test]
fn a_locked_or_taken_run_directory_is_refused() {
    let run = tmpdir("locked");
    std::fs::create_dir_all(&run).expect("dir");
    let lock = train::lock_run(&run).expect("first lock");
    let e = train::train(&mlp(2), &run, &RunOptions::default(), &NoProgress)
        .expect_err("a second training into a locked directory");
    assert!(e.to_string().contains("another training"), "{e}");
    assert!(
        !run.join("config.toml").exists(),
        "the refused run wrote nothing"
    );
    drop(lock);
    train::train(&mlp(2), &run, &RunOptions::default(), &NoProgress).expect("free again");
    let e = train::train(&mlp(2), &run, &RunOptions::default(), &NoProgress)
        .expect_err("a finished run is never overwritten");
    assert!(
        e.to_string().contains("already holds a training run"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(run);
}

#[test]
fn of_two_concurrent_trainings_into_one_directory_exactly_one_succeeds() {
    let run = tmpdir("race");
    let cfg = mlp(4);
    let results: Vec<Result<_, TrainError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|_| s.spawn(|| train::train(&cfg, &run, &RunOptions::default(), &NoProgress)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("no panic"))
            .collect()
    });
    let ok = results.iter().filter(|r| r.is_ok()).count();
    assert_eq!(ok, 1, "{results:?}");
    // The survivor's log is whole: a header and one row per episode, numbered in order.
    let text = csv(&run);
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 4);
    for (i, r) in rows.iter().enumerate() {
        assert!(r.starts_with(&format!("{},", i + 1)), "{r}");
    }
    let _ = std::fs::remove_dir_all(run);
}

#[test]
fn resume_and_eval_use_the_runs_own_circuit_and_refuse_a_changed_one() {
    let base = tmpdir("own-circuit");
    std::fs::create_dir_all(&base).expect("dir");
    let original = base.join("policy.cv");
    std::fs::write(&original, DEFAULT_CIRCUIT).expect("circuit");
    let cfg = photonic(&original, 4);
    let (whole, killed) = (base.join("whole"), base.join("killed"));
    train::train(&cfg, &whole, &RunOptions::default(), &NoProgress).expect("run");
    assert!(matches!(
        train::train(&cfg, &killed, &kill_after(3), &NoProgress),
        Err(TrainError::Interrupted(3))
    ));
    let before = train::eval(&ckpt(&whole), 3, true, 1)
        .expect("eval")
        .returns;
    // The original file is gone: resume and eval read RUN/circuit.cv.
    std::fs::remove_file(&original).expect("remove");
    let stored = train::load_run_config(&killed).expect("config");
    train::resume(&stored, &killed, &RunOptions::default(), &NoProgress).expect("resume");
    assert_eq!(csv_results(&whole), csv_results(&killed));
    assert_eq!(
        train::eval(&ckpt(&whole), 3, true, 1)
            .expect("eval")
            .returns,
        before
    );
    // Another circuit under the original name changes nothing either.
    std::fs::write(&original, "this is not a circuit").expect("overwrite");
    assert_eq!(
        train::eval(&ckpt(&whole), 3, true, 1)
            .expect("eval")
            .returns,
        before
    );
    // An edited run copy is refused by both, naming the hash.
    let copy = whole.join("circuit.cv");
    std::fs::write(&copy, format!("{DEFAULT_CIRCUIT}\n# edited\n")).expect("edit");
    let e = train::eval(&ckpt(&whole), 1, true, 1).expect_err("changed circuit");
    assert!(e.to_string().contains("hash"), "{e}");
    let mut more = train::load_run_config(&whole).expect("config");
    more.episodes = 6;
    let e = train::resume(&more, &whole, &RunOptions::default(), &NoProgress)
        .expect_err("changed circuit");
    assert!(e.to_string().contains("the circuit changed"), "{e}");
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn a_training_checkpoint_is_the_parameter_file_of_run_grad_and_eval() {
    let base = tmpdir("params");
    std::fs::create_dir_all(&base).expect("dir");
    let original = base.join("policy.cv");
    std::fs::write(&original, DEFAULT_CIRCUIT).expect("circuit");
    let run = base.join("run");
    train::train(
        &photonic(&original, 2),
        &run,
        &RunOptions::default(),
        &NoProgress,
    )
    .expect("run");
    let st = checkpoint::load(&ckpt(&run)).expect("checkpoint");
    let text = std::fs::read_to_string(ckpt(&run)).expect("read");
    let program = compile_source("policy.cv", DEFAULT_CIRCUIT).expect("compiles");
    // The named params read back are the trained flat vector, value for value.
    let flat = params_from_json(&program, &text).expect("a checkpoint is a params file");
    assert_eq!(flat, st.actor_params);
    // `{"params": ...}` alone (the checkpoint's field as a file) reads the same.
    let bare = serde_json::json!({ "params": st.params }).to_string();
    assert_eq!(params_from_json(&program, &bare).expect("bare"), flat);
    // `cvc run --params CHECKPOINT` evaluates the trained circuit: different from the
    // circuit at its initial parameters, equal to the bare file's.
    let report = |params_json: Option<String>| {
        run_program(
            &program,
            &ExecRunOptions {
                params_json,
                cutoff: Some(6),
                grad: true,
                inputs: vec![("s".into(), vec![0.1, -0.2])],
                ..ExecRunOptions::default()
            },
        )
        .expect("runs")
    };
    let trained = report(Some(text));
    assert_eq!(trained.outputs, report(Some(bare)).outputs);
    assert_ne!(trained.outputs, report(None).outputs);
    // A key that names no param is refused, not ignored.
    let extra = serde_json::json!({ "params": { "th": flat, "thx": [1.0] } }).to_string();
    let e = params_from_json(&program, &extra).expect_err("unknown key");
    assert!(e.to_string().contains("`thx`"), "{e}");
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn a_garbled_log_row_inside_the_checkpoints_range_is_refused_on_resume() {
    let run = tmpdir("garbled");
    let cfg = mlp(6);
    assert!(train::train(&cfg, &run, &kill_after(5), &NoProgress).is_err());
    // The checkpoint covers episodes 1..=4; garble episode 3's return.
    let path = train::agent_dir(&run, 0).join("episodes.csv");
    let text = csv(&run);
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cols: Vec<String> = lines[3].split(',').map(String::from).collect();
    cols[1] = format!("{}1", cols[1]);
    lines[3] = cols.join(",");
    std::fs::write(&path, lines.join("\n") + "\n").expect("write");
    let stored = train::load_run_config(&run).expect("config");
    let e =
        train::resume(&stored, &run, &RunOptions::default(), &NoProgress).expect_err("garbled row");
    let msg = e.to_string();
    assert!(msg.contains("line 4") && msg.contains("episode 3"), "{msg}");
    // Named once, not twice.
    assert_eq!(msg.matches("episodes.csv").count(), 1, "{msg}");
    // A row beyond the checkpoint (episode 5) is simply replaced on resume.
    lines[3] = text.lines().nth(3).expect("row").to_string();
    lines[5] = "garbage".into();
    std::fs::write(&path, lines.join("\n") + "\n").expect("write");
    train::resume(&stored, &run, &RunOptions::default(), &NoProgress).expect("resume");
    assert_eq!(csv(&run).lines().count(), 7);
    let _ = std::fs::remove_dir_all(run);
}

/// (what, how to break the setting, the message expected).
type Case = (&'static str, fn(&mut Config), &'static str);

#[test]
fn every_setting_is_validated_with_its_range_before_anything_is_written() {
    let cases: [Case; 12] = [
        (
            "adam_beta1 = 1",
            |c| c.adam_beta1 = 1.0,
            "adam_beta1 must be in [0, 1)",
        ),
        (
            "adam_beta1 = 2",
            |c| c.adam_beta1 = 2.0,
            "adam_beta1 must be in [0, 1)",
        ),
        (
            "adam_beta2 = -0.1",
            |c| c.adam_beta2 = -0.1,
            "adam_beta2 must be in [0, 1)",
        ),
        ("gamma = 2", |c| c.gamma = 2.0, "gamma must be in [0, 1]"),
        ("lam = 50", |c| c.lam = 50.0, "lam must be in [0, 1]"),
        ("epochs = 0", |c| c.epochs = 0, "epochs must be >= 1"),
        (
            "clip_eps = 0",
            |c| c.clip_eps = 0.0,
            "clip_eps must be a finite number > 0",
        ),
        ("episodes = 0", |c| c.episodes = 0, "episodes must be >= 1"),
        (
            "adam_eps = 0",
            |c| c.adam_eps = 0.0,
            "adam_eps must be a finite number > 0",
        ),
        (
            "actor_lr = nan",
            |c| c.actor_lr = f64::NAN,
            "actor_lr must be a finite number > 0",
        ),
        (
            "c2 = -1",
            |c| c.c2 = -1.0,
            "c2 must be a finite number >= 0",
        ),
        (
            "agents = 100000",
            |c| c.agents = 100_000,
            "agents must be in 1..=10000",
        ),
    ];
    for (what, set, expected) in cases {
        let mut cfg = mlp(2);
        set(&mut cfg);
        let e = cfg.validate().expect_err(what);
        assert!(e.contains(expected), "{what}: {e}");
        let run = tmpdir("invalid");
        let e = train::train(&cfg, &run, &RunOptions::default(), &NoProgress).expect_err(what);
        assert!(e.to_string().contains(expected), "{what}: {e}");
        assert!(!run.exists(), "{what}: nothing may be written");
    }
    // The TOML form goes through the same check, and every bad key is reported at once.
    let cfg = Config::from_toml_str("gamma = 2.0\nepochs = 0\n").expect("parses");
    let e = cfg.validate().expect_err("bad TOML settings");
    assert!(e.contains("gamma") && e.contains("epochs"), "{e}");
    // The defaults (the paper's settings) are valid.
    Config::default().validate().expect("defaults");
}

#[test]
fn transition_buffers_past_the_memory_limit_are_refused_with_the_flag() {
    let run = tmpdir("memory");
    let cfg = Config {
        horizon: 1_000_000_000,
        memory_size: 1_000_000_000,
        ..mlp(1)
    };
    let e = train::train(&cfg, &run, &RunOptions::default(), &NoProgress).expect_err("16 GB");
    let msg = e.to_string();
    assert!(
        msg.contains("bytes") && msg.contains("--max-bytes"),
        "{msg}"
    );
    assert!(!run.exists());
    // A raised limit lets a modest buffer through (one update per 2,000-step episode).
    let cfg = Config {
        horizon: 2000,
        memory_size: 2000,
        ..mlp(1)
    };
    let tight = RunOptions {
        max_bytes: 1000,
        ..RunOptions::default()
    };
    assert!(train::train(&cfg, &run, &tight, &NoProgress).is_err());
    train::train(&cfg, &run, &RunOptions::default(), &NoProgress).expect("fits");
    let _ = std::fs::remove_dir_all(run);
}
