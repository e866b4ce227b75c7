//! `cvc sweep` on the local engine: plans are stable (ids are the FNV-1a hash of each trial's
//! config and circuit), a sweep's agents equal those of separate `cvc train` runs bit for bit,
//! the merged results do not depend on the worker count, a sweep killed mid-run resumes to the
//! same results, failures are reported with their reason, and bad sweep files are refused.

mod sweep_common;
use cvc::sweep::merge::{cell_row, load_run_agents};
use cvc::sweep::plan::load_plan;
use cvc::sweep::spec::Spec;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use sweep_common::{ok, tiny_spec, without_cpu};

const CVC: &str = env!("CARGO_BIN_EXE_cvc");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cvc-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn cvc(args: &[&str], cwd: &Path) -> Output {
    Command::new(CVC)
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run cvc")
}

/// Columns 1-10 of an episodes.csv (the deterministic ones; wall and CPU time follow).
fn csv_results(path: &Path) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| l.split(',').take(10).collect::<Vec<_>>().join(",") + "\n")
        .collect()
}

/// FNV-1a 64 (offset basis 0xcbf29ce484222325, prime 0x100000001b3), written out here so
/// the ids are checked against the published definition.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[test]
fn plans_are_stable_and_ids_hash_each_trials_config() {
    let d = scratch("plan");
    std::fs::write(d.join("tiny.toml"), tiny_spec(20)).expect("write");
    ok(cvc(&["sweep", "plan", "tiny.toml", "--dir", "a"], &d));
    ok(cvc(&["sweep", "plan", "tiny.toml", "--dir", "b"], &d));
    // Planning again into the same directory is idempotent.
    ok(cvc(&["sweep", "plan", "tiny.toml", "--dir", "a"], &d));
    let a = std::fs::read_to_string(d.join("a/trials.jsonl")).expect("plan a");
    let b = std::fs::read_to_string(d.join("b/trials.jsonl")).expect("plan b");
    assert_eq!(a, b, "the same file plans the same trials");
    let trials = load_plan(&d.join("a")).expect("load");
    assert_eq!(
        trials.len(),
        8,
        "2 x 2 cells x 2 seeds, one agent per trial"
    );
    let mut ids = std::collections::HashSet::new();
    for t in &trials {
        assert!(ids.insert(t.id.clone()), "ids are distinct");
        assert_eq!((t.agents, t.config.agents), (1, 1));
        assert_eq!(t.config.first_agent, t.first_agent);
        let toml = std::fs::read(d.join("a/trials").join(&t.id).join("config.toml")).expect("cfg");
        let mut bytes = toml.clone();
        bytes.push(0);
        assert_eq!(t.id, format!("{:016x}", fnv1a64(&bytes)));
    }
    // Cells in order (first axis outermost), seeds 0 and 1 in each.
    let cells: Vec<(String, usize)> = trials
        .iter()
        .map(|t| (t.cell_label.clone(), t.first_agent))
        .collect();
    assert_eq!(cells[0], ("CartPole-v0, 0.01".to_string(), 0));
    assert_eq!(cells[1], ("CartPole-v0, 0.01".to_string(), 1));
    assert_eq!(cells[7], ("CartPole-v1, 0.02".to_string(), 1));
    let commands = std::fs::read_to_string(d.join("a/commands.txt")).expect("commands");
    assert_eq!(commands.lines().count(), 8);
    assert!(commands.contains("train --config config.toml --out run"));
    // Another sweep file is refused in a directory that holds a plan.
    std::fs::write(d.join("tiny.toml"), tiny_spec(21)).expect("write");
    let out = cvc(&["sweep", "plan", "tiny.toml", "--dir", "a"], &d);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("holds another plan"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sweep_equals_separate_train_runs_and_does_not_depend_on_workers() {
    let d = scratch("equal");
    std::fs::write(d.join("tiny.toml"), tiny_spec(40)).expect("write");
    for (dir, workers) in [("w1", "1"), ("w2", "2")] {
        let out = ok(cvc(
            &[
                "sweep",
                "run",
                "tiny.toml",
                "--dir",
                dir,
                "--workers",
                workers,
            ],
            &d,
        ));
        assert!(String::from_utf8_lossy(&out.stdout).contains("| CartPole-v1, 0.02 |"));
    }
    for f in ["merged/table.csv", "merged/agents.csv"] {
        assert_eq!(
            without_cpu(&d.join("w1").join(f)),
            without_cpu(&d.join("w2").join(f)),
            "{f}: 1 vs 2 workers"
        );
    }
    let trials = load_plan(&d.join("w1")).expect("load");
    let table = std::fs::read_to_string(d.join("w1/merged/table.csv")).expect("table");
    // Each cell, trained as one `cvc train --agents 2` run, gives the same agents and row.
    for (cell, (env, lr)) in [
        ("CartPole-v0", "0.01"),
        ("CartPole-v0", "0.02"),
        ("CartPole-v1", "0.01"),
        ("CartPole-v1", "0.02"),
    ]
    .into_iter()
    .enumerate()
    {
        let sep = format!("sep{cell}");
        ok(cvc(
            &[
                "train",
                "--policy",
                "mlp:4",
                "--episodes",
                "40",
                "--seed",
                "3",
                "--checkpoint-every",
                "5",
                "--env",
                env,
                "--actor-lr",
                lr,
                "--agents",
                "2",
                "--out",
                &sep,
                "--no-progress",
            ],
            &d,
        ));
        let ts: Vec<_> = trials.iter().filter(|t| t.cell == cell).collect();
        assert_eq!(ts.len(), 2);
        for t in &ts {
            assert_eq!(
                csv_results(&t.run_dir(&d.join("w1")).join("agent_000/episodes.csv")),
                csv_results(
                    &d.join(&sep)
                        .join(format!("agent_{:03}/episodes.csv", t.first_agent))
                ),
                "cell {cell}, agent {}",
                t.first_agent
            );
        }
        let run = load_run_agents(&d.join(&sep), 0).expect("separate run");
        let row = cell_row(
            &ts[0].cell_label,
            &ts[0].coords,
            2,
            &run.env,
            run.threshold,
            &run.agents,
        );
        let line = table
            .lines()
            .nth(cell + 1)
            .expect("row")
            .rsplit_once(',')
            .expect("cpu column")
            .0
            .to_string();
        let (m, s) = row.final_ma20;
        let threshold = run.threshold.expect("CartPole has a threshold");
        let expect_prefix = format!(
            "\"{}\",{env},{lr},{env},{threshold},2,2,{},{m},{s},",
            row.label, row.kept
        );
        assert!(
            line.starts_with(&expect_prefix),
            "merged row `{line}` vs separate run `{expect_prefix}`"
        );
    }
    // `cvc report` on a sweep directory is its merge.
    let out = ok(cvc(&["report", "w1", "--out", "rep"], &d));
    assert!(String::from_utf8_lossy(&out.stdout).contains("# Sweep `tiny`"));
    assert!(d.join("rep/table.md").exists() && d.join("rep/CartPole-v0__0_01.svg").exists());
    let st = ok(cvc(&["sweep", "status", "w1"], &d));
    assert!(String::from_utf8_lossy(&st.stdout)
        .contains("8 trials: 8 done, 0 running, 0 failed, 0 pending"));
    let _ = std::fs::remove_dir_all(&d);
}

fn interrupted(dir: &Path) -> bool {
    load_plan(dir).expect("plan").iter().any(|t| {
        let run = t.run_dir(dir);
        run.join("agent_000/checkpoint.json").exists() && !run.join("summary.json").exists()
    })
}

#[test]
fn a_sweep_killed_mid_run_resumes_to_the_same_results() {
    use std::os::unix::process::CommandExt as _;
    let d = scratch("resume");
    std::fs::write(d.join("tiny.toml"), tiny_spec(150)).expect("write");
    ok(cvc(
        &[
            "sweep",
            "run",
            "tiny.toml",
            "--dir",
            "whole",
            "--workers",
            "2",
        ],
        &d,
    ));
    ok(cvc(&["sweep", "plan", "tiny.toml", "--dir", "cut"], &d));
    // The engine and its trials in one process group, killed together as a terminal's
    // Ctrl-C or a lost node would, once a trial is part-way (a checkpoint, no summary).
    let mut engine = Command::new(CVC)
        .args([
            "sweep",
            "run",
            "tiny.toml",
            "--dir",
            "cut",
            "--workers",
            "2",
        ])
        .current_dir(&d)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .process_group(0)
        .spawn()
        .expect("engine");
    let start = Instant::now();
    while !interrupted(&d.join("cut")) {
        assert!(
            start.elapsed() < Duration::from_secs(120)
                && engine.try_wait().expect("wait").is_none(),
            "the sweep ended before a trial could be interrupted"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    // SAFETY: signals the process group we created (its id is the engine's pid).
    unsafe { libc::kill(-(engine.id() as i32), libc::SIGKILL) };
    engine.wait().expect("reap");
    assert!(interrupted(&d.join("cut")), "a trial was cut mid-run");
    // The killed processes take a moment to go; then status sees the interrupted trials.
    let start = Instant::now();
    let st = loop {
        let st =
            String::from_utf8_lossy(&ok(cvc(&["sweep", "status", "cut"], &d)).stdout).into_owned();
        if !st.contains(" running ") || start.elapsed() > Duration::from_secs(10) {
            break st;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(
        st.contains("interrupted after") && st.contains(", 0 running,"),
        "{st}"
    );
    let again = ok(cvc(&["sweep", "run", "cut", "--workers", "2"], &d));
    assert!(String::from_utf8_lossy(&again.stderr).contains("resume "));
    for f in ["merged/table.csv", "merged/agents.csv"] {
        assert_eq!(
            without_cpu(&d.join("whole").join(f)),
            without_cpu(&d.join("cut").join(f)),
            "{f}: killed and resumed vs whole"
        );
    }
    for t in load_plan(&d.join("whole")).expect("plan") {
        let csv =
            |root: &str| csv_results(&t.run_dir(&d.join(root)).join("agent_000/episodes.csv"));
        assert_eq!(csv("whole"), csv("cut"), "trial {}", t.id);
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_failing_trial_is_retried_then_reported_with_its_reason() {
    let d = scratch("fail");
    std::fs::write(d.join("broken.cv"), "name broken\nDgat(0.5) | 0\n").expect("circuit");
    std::fs::write(
        d.join("f.toml"),
        r#"
seeds = 1
[base]
episodes = 5
[[axis]]
name = "actor"
points = [{ label = "mlp", policy = "mlp:4" }, { label = "broken", policy = "circuit", circuit = "broken.cv" }]
"#,
    )
    .expect("spec");
    let out = cvc(
        &["sweep", "run", "f.toml", "--dir", "s", "--retries", "1"],
        &d,
    );
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("1 trial(s) failed"), "{err}");
    assert!(err.contains("retry "), "{err}");
    assert!(err.contains("Dgat"), "the reason names the error: {err}");
    let st = String::from_utf8_lossy(&ok(cvc(&["sweep", "status", "s"], &d)).stdout).into_owned();
    assert!(
        st.contains("failed   broken (agent 0)  after 2 attempt(s)"),
        "{st}"
    );
    assert!(
        st.contains("2 trials: 1 done, 0 running, 1 failed, 0 pending"),
        "{st}"
    );
}

#[test]
fn bad_sweep_files_are_refused_with_the_reason() {
    let p = Path::new("s.toml");
    let cases = [
        (
            "seeds = 2\n[base]\nagents = 3\n",
            "`agents` is set by the sweep",
        ),
        ("seeds = 2\n[base]\nepisodez = 3\n", "episodez"),
        ("[base]\nepisodes = 3\n", "`seeds = N` is required"),
        (
            "seeds = 1\nbase.episodes = 3\nextra = 1\n",
            "unknown top-level key `extra`",
        ),
        (
            "seeds = 1\n[[axis]]\nkey = \"tau\"\nvalues = []\n",
            "`values` is empty",
        ),
        (
            "seeds = 1\n[[axis]]\nkey = \"tau\"\nvalues = [-1.0]\n",
            "tau must be a finite number > 0",
        ),
        (
            "seeds = 1\n[[axis]]\npoints = [{ label = \"a\" }, { label = \"a\", tau = 2.0 }]\n",
            "both named `a`",
        ),
    ];
    for (text, want) in cases {
        let e = Spec::from_str(p, text).expect_err(text).to_string();
        assert!(
            e.contains(want) && e.starts_with("s.toml: "),
            "`{text}`: {e}"
        );
    }
}
