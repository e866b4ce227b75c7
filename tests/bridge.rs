//! The gymnasium bridge against the real gymnasium: reference episodes, the native ports step for
//! step, a Discrete observation, refused spaces, resume, and every failure path. Tests that need
//! gymnasium read the interpreter from `CVC_PYTHON` (`.ci/run` sets it) and print a skip notice
//! without it.

use cvc::rl::env::bridge::{BridgeOptions, GymBridge};
use cvc::rl::env::{make, native_ids, Action, Env, EnvError, Space, Step};
use cvc::rl::seed::Pcg64;
use serde::Deserialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The interpreter with gymnasium, or `None` after printing why the test is skipped. Written to
/// the real stderr (not the captured one) so the notice shows in a passing run.
fn python(test: &str) -> Option<PathBuf> {
    match std::env::var_os("CVC_PYTHON") {
        Some(p) if !p.is_empty() => Some(PathBuf::from(p)),
        _ => {
            notice(&format!(
                "skipped: CVC_PYTHON not set ({test} needs a Python with gymnasium==1.4.0; \
                 .ci/run creates one)"
            ));
            None
        }
    }
}

/// One line on the process's stderr in a single write, past the test harness's capture.
fn notice(line: &str) {
    let _ = std::io::stderr().write_all(format!("{line}\n").as_bytes());
}

fn start(py: &Path, id: &str, seed: u64) -> Result<GymBridge, EnvError> {
    let opts = BridgeOptions {
        python: Some(py.to_path_buf()),
        ..BridgeOptions::default()
    };
    GymBridge::start(id, seed, &opts)
}

const FIXTURES: &str = "tests.fixtures.gym_bridge.cvc_test_envs";

#[derive(Deserialize)]
#[serde(untagged)]
enum RefAction {
    Discrete(usize),
    Continuous(Vec<f64>),
}

#[derive(Deserialize)]
struct Episode {
    id: String,
    reset_seed: Option<u64>,
    init_obs: Vec<f64>,
    actions: Vec<RefAction>,
    obs: Vec<Vec<f64>>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

fn episodes(env_id: &str) -> Vec<Episode> {
    let path = format!("tests/fixtures/gym_bridge/{env_id}.jsonl");
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{path}: {e}"))
        .lines()
        .map(|l| serde_json::from_str(l).expect("fixture record"))
        .collect()
}

/// f32 observations: equal, or one f32 ulp apart where numpy's SIMD sin/cos rounds the last f64
/// bit differently (the reference README's tolerance).
fn obs_match(a: f64, b: f64, exact: bool) -> bool {
    if exact {
        return a.to_bits() == b.to_bits();
    }
    let (x, y) = (a as f32, b as f32);
    x == y || (x.to_bits() as i64 - y.to_bits() as i64).abs() <= 1
}

fn reward_match(a: f64, b: f64, exact: bool) -> bool {
    if exact {
        a.to_bits() == b.to_bits()
    } else {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
    }
}

/// Replay every fixture episode of `env_id` through the bridge: a seeded record starts a new
/// child, an unseeded one continues the previous child's generator.
fn replay_reference(env_id: &str, exact: bool) {
    let Some(py) = python(&format!("bridge replay of {env_id}")) else {
        return;
    };
    let mut bridge: Option<GymBridge> = None;
    for ep in episodes(env_id) {
        if let Some(seed) = ep.reset_seed {
            bridge = Some(start(&py, env_id, seed).expect("bridge starts"));
        }
        let env = bridge.as_mut().expect("first record is seeded");
        let mut obs = vec![0.0; ep.init_obs.len()];
        env.reset(&mut obs).unwrap();
        for (k, (&a, &b)) in obs.iter().zip(&ep.init_obs).enumerate() {
            assert!(
                obs_match(a, b, exact),
                "{} reset obs[{k}]: {a} vs {b}",
                ep.id
            );
        }
        for (t, act) in ep.actions.iter().enumerate() {
            let action = match act {
                RefAction::Discrete(a) => Action::Discrete(*a),
                RefAction::Continuous(v) => Action::Continuous(v),
            };
            let s = env.step(action, &mut obs).unwrap();
            for (k, (&a, &b)) in obs.iter().zip(&ep.obs[t]).enumerate() {
                assert!(
                    obs_match(a, b, exact),
                    "{} t={t} obs[{k}]: {a} vs {b}",
                    ep.id
                );
            }
            assert!(
                reward_match(s.reward, ep.rewards[t], exact),
                "{} t={t} reward {} vs {}",
                ep.id,
                s.reward,
                ep.rewards[t]
            );
            assert_eq!(
                (s.terminated, s.truncated),
                (ep.terminated[t], ep.truncated[t]),
                "{} t={t} flags",
                ep.id
            );
        }
    }
}

#[test]
fn cartpole_v1_replays_the_reference_episodes_bit_for_bit() {
    replay_reference("CartPole-v1", true);
}

#[test]
fn pendulum_v1_replays_the_reference_episodes() {
    replay_reference("Pendulum-v1", false);
}

#[test]
fn spec_comes_from_gymnasium() {
    let Some(py) = python("spec_comes_from_gymnasium") else {
        return;
    };
    let b = start(&py, "CartPole-v1", 0).unwrap();
    let spec = b.spec();
    assert_eq!(spec.id, "gym:CartPole-v1");
    assert_eq!(spec.action, Space::Discrete(2));
    assert_eq!(spec.max_episode_steps, Some(500));
    assert_eq!(spec.reward_threshold, Some(475.0));
    let Space::Box { low, high } = &spec.observation else {
        panic!("CartPole's observation is a Box");
    };
    // float32 bounds as exact f64: 2 * 2.4 and 2 * (12 degrees in radians), then infinities.
    assert_eq!(high[0], f64::from(4.8f32));
    assert_eq!(
        high[2],
        f64::from((2.0 * 12.0 * 2.0 * std::f64::consts::PI / 360.0) as f32)
    );
    assert_eq!((high[1], high[3]), (f64::INFINITY, f64::INFINITY));
    assert_eq!(low.iter().map(|v| -v).collect::<Vec<_>>(), *high);
    assert_eq!(b.gymnasium_version(), "1.4.0");

    let p = start(&py, "Pendulum-v1", 0).unwrap();
    assert_eq!(
        p.spec().action,
        Space::Box {
            low: vec![-2.0],
            high: vec![2.0]
        }
    );
    assert_eq!(p.spec().max_episode_steps, Some(200));
    assert_eq!(p.spec().reward_threshold, None);

    // gymnasium's make(id, max_episode_steps=N) overrides the registered limit.
    let opts = BridgeOptions {
        python: Some(py.clone()),
        max_episode_steps: Some(7),
        ..BridgeOptions::default()
    };
    let mut short = GymBridge::start("Pendulum-v1", 3, &opts).unwrap();
    assert_eq!(short.spec().max_episode_steps, Some(7));
    let mut obs = [0.0; 3];
    short.reset(&mut obs).unwrap();
    let flags: Vec<bool> = (0..7)
        .map(|_| {
            short
                .step(Action::Continuous(&[0.0]), &mut obs)
                .unwrap()
                .truncated
        })
        .collect();
    assert_eq!(flags, [false, false, false, false, false, false, true]);
}

/// Deterministic action stream for the comparisons (independent of both environments).
fn actions(seed: u64, n: usize, space: &Space) -> Vec<Vec<f64>> {
    let mut g = Pcg64::from_seed(seed);
    (0..n)
        .map(|_| match space {
            Space::Discrete(k) => vec![(g.next_u64() % *k as u64) as f64],
            // Beyond the bounds a fifth of the time, to exercise clipping on both sides.
            Space::Box { low, high } => low
                .iter()
                .zip(high)
                .map(|(l, h)| g.uniform(1.2 * l, 1.2 * h))
                .collect(),
        })
        .collect()
}

fn as_action<'a>(space: &Space, a: &'a [f64]) -> Action<'a> {
    match space {
        Space::Discrete(_) => Action::Discrete(a[0] as usize),
        Space::Box { .. } => Action::Continuous(a),
    }
}

/// Run `episodes` episodes, returning every observation, reward and flag pair.
fn trajectory(env: &mut dyn Env, episodes: usize, seed: u64) -> Vec<(Vec<f64>, Option<Step>)> {
    let spec = env.spec().clone();
    let mut obs = vec![0.0; spec.observation.value_len()];
    let acts = actions(seed, 4000, &spec.action);
    let mut acts = acts.iter();
    let mut out = Vec::new();
    for _ in 0..episodes {
        env.reset(&mut obs).unwrap();
        out.push((obs.clone(), None));
        loop {
            let a = acts.next().expect("enough actions");
            let s = env.step(as_action(&spec.action, a), &mut obs).unwrap();
            out.push((obs.clone(), Some(s)));
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    out
}

fn same_as_native(id: &str, exact: bool) {
    let Some(py) = python(&format!("bridge vs native {id}")) else {
        return;
    };
    if !native_ids().contains(&id) {
        notice(&format!("skipped: {id} has no native port to compare with"));
        return;
    }
    for seed in [0u64, 17, 4_294_967_301] {
        let mut native = make(id, seed, None).unwrap();
        let mut bridged = start(&py, id, seed).unwrap();
        let mut spec = bridged.spec().clone();
        spec.id = id.to_string();
        assert_eq!(&spec, native.spec(), "{id}: spec");
        let n = trajectory(native.as_mut(), 4, seed);
        let b = trajectory(&mut bridged, 4, seed);
        assert_eq!(n.len(), b.len(), "{id} seed {seed}: episode lengths");
        for (t, ((on, sn), (ob, sb))) in n.iter().zip(&b).enumerate() {
            for (k, (&x, &y)) in on.iter().zip(ob).enumerate() {
                assert!(
                    obs_match(x, y, exact),
                    "{id} seed {seed} t={t} obs[{k}]: {x} vs {y}"
                );
            }
            match (sn, sb) {
                (Some(sn), Some(sb)) => {
                    assert!(
                        reward_match(sn.reward, sb.reward, exact),
                        "{id} t={t} reward"
                    );
                    assert_eq!(
                        (sn.terminated, sn.truncated),
                        (sb.terminated, sb.truncated),
                        "{id} seed {seed} t={t} flags"
                    );
                }
                (None, None) => {}
                _ => panic!("{id} seed {seed} t={t}: episodes end at different steps"),
            }
        }
    }
}

#[test]
fn bridged_cartpole_v1_equals_the_native_port() {
    same_as_native("CartPole-v1", true);
}

#[test]
fn bridged_pendulum_v1_equals_the_native_port() {
    same_as_native("Pendulum-v1", false);
}

#[test]
fn make_builds_gym_ids_through_the_bridge() {
    let Some(py) = python("make_builds_gym_ids_through_the_bridge") else {
        return;
    };
    // `make` reads CVC_PYTHON itself, which the guard above found set.
    let _ = py;
    let mut env = make("gym:CartPole-v1", 5, None).unwrap();
    assert_eq!(env.spec().id, "gym:CartPole-v1");
    let mut obs = [0.0; 4];
    env.reset(&mut obs).unwrap();
    assert!(
        obs.iter().all(|v| v.abs() <= 0.05),
        "reset draws from U(-0.05, 0.05)"
    );
}

#[test]
fn frozen_lake_has_a_discrete_observation_and_seeded_slippery_steps() {
    let Some(py) = python("FrozenLake-v1 through the bridge") else {
        return;
    };
    let mut a = start(&py, "FrozenLake-v1", 21).unwrap();
    assert_eq!(a.spec().observation, Space::Discrete(16));
    assert_eq!(a.spec().action, Space::Discrete(4));
    assert_eq!(a.spec().max_episode_steps, Some(100));
    assert_eq!(a.spec().reward_threshold, Some(0.7));
    // The 4x4 map "SFFF", "FHFH", "FFFH", "HFFG": holes end the episode with 0, the goal with 1.
    let holes = [5usize, 7, 11, 12];
    let traj = trajectory(&mut a, 30, 21);
    for (obs, step) in &traj {
        let cell = obs[0];
        assert!(
            cell.fract() == 0.0 && (0.0..16.0).contains(&cell),
            "index {cell}"
        );
        match step {
            None => assert_eq!(cell, 0.0, "episodes start on S"),
            Some(s) => {
                let c = cell as usize;
                assert_eq!(s.terminated, holes.contains(&c) || c == 15, "cell {c}");
                assert_eq!(s.reward, if c == 15 { 1.0 } else { 0.0 }, "cell {c}");
            }
        }
    }
    // Slippery moves draw from np_random: the seed alone fixes the whole run.
    let mut b = start(&py, "FrozenLake-v1", 21).unwrap();
    assert_eq!(trajectory(&mut b, 30, 21), traj);
    let mut c = start(&py, "FrozenLake-v1", 22).unwrap();
    assert_ne!(
        trajectory(&mut c, 30, 21),
        traj,
        "another seed, another run"
    );
}

#[test]
fn resumed_generators_continue_identically() {
    let Some(py) = python("bridge resume") else {
        return;
    };
    for id in ["CartPole-v1", "FrozenLake-v1"] {
        let mut a = start(&py, id, 11).unwrap();
        let before = trajectory(&mut a, 3, 1);
        let words = a.rng_words();
        let after = trajectory(&mut a, 3, 2);
        // A fresh child with another seed takes over the saved generator.
        let mut b = start(&py, id, 999).unwrap();
        b.set_rng_words(&words).unwrap();
        assert_eq!(b.rng_words(), words, "{id}: restored words read back");
        assert_eq!(trajectory(&mut b, 3, 2), after, "{id}: resumed episodes");
        // Words saved before the first reset carry the seed: the resumed child seeds itself.
        let fresh = start(&py, id, 11).unwrap().rng_words();
        let mut c = start(&py, id, 999).unwrap();
        c.set_rng_words(&fresh).unwrap();
        assert_eq!(
            trajectory(&mut c, 3, 1),
            before,
            "{id}: resumed before any episode"
        );
    }
    // Bad words are refused with a reason.
    let mut d = start(&py, "CartPole-v1", 1).unwrap();
    assert!(d.set_rng_words(&[1, 2]).is_err());
    assert!(d
        .set_rng_words(&[7, 0, 0, 0])
        .unwrap_err()
        .contains("not a gymnasium bridge"));
}

#[test]
fn checkpoint_words_hold_numpys_pcg64_state() {
    let Some(py) = python("bridge generator words") else {
        return;
    };
    // CartPole's reset draws 4 uniforms (one u64 each) and its steps none: after k episodes the
    // child's PCG64 is PCG64(SeedSequence(seed)) advanced 4k times, as cvc's own port computes.
    let seed = 4_294_967_301;
    let mut b = start(&py, "CartPole-v1", seed).unwrap();
    trajectory(&mut b, 3, 5);
    let w = b.rng_words();
    let mut g = Pcg64::from_seed(seed);
    for _ in 0..12 {
        g.next_u64();
    }
    let (state, inc) = g.parts();
    let child = &w[4..];
    assert_eq!(child.len(), 7);
    assert_eq!((u128::from(child[1]) << 64) | u128::from(child[2]), state);
    assert_eq!((u128::from(child[3]) << 64) | u128::from(child[4]), inc);
    assert_eq!(w[2], 3, "episode count");
}

fn err_text<T>(r: Result<T, EnvError>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn spaces_the_trainer_cannot_feed_are_refused_by_name() {
    let Some(py) = python("refused spaces") else {
        return;
    };
    let e = err_text(start(&py, &format!("{FIXTURES}:CvcDictObs-v0"), 0));
    assert!(e.contains("observation space Dict("), "{e}");
    assert!(e.contains("Discrete(3)"), "{e}");
    let e = err_text(start(&py, "Blackjack-v1", 0));
    assert!(
        e.contains("observation space Tuple(Discrete(32), Discrete(11), Discrete(2))"),
        "{e}"
    );
}

#[test]
fn unknown_ids_get_gymnasiums_message() {
    let Some(py) = python("unknown gym id") else {
        return;
    };
    let e = err_text(start(&py, "NoSuchEnv-v0", 0));
    assert!(e.contains("gym:NoSuchEnv-v0"), "{e}");
    assert!(
        e.contains("NameNotFound") && e.contains("doesn't exist"),
        "{e}"
    );
}

#[test]
fn a_child_killed_mid_episode_is_reported_with_episode_and_step() {
    let Some(py) = python("killed child") else {
        return;
    };
    let mut b = start(&py, "CartPole-v1", 3).unwrap();
    let mut obs = [0.0; 4];
    b.reset(&mut obs).unwrap();
    for _ in 0..3 {
        b.step(Action::Discrete(0), &mut obs).unwrap();
    }
    // SAFETY: signalling our own child process.
    assert_eq!(
        unsafe { libc::kill(b.child_pid() as i32, libc::SIGKILL) },
        0
    );
    let e = err_text(b.step(Action::Discrete(1), &mut obs));
    assert!(
        e.contains("died while stepping (episode 1 of this environment, step 4)"),
        "{e}"
    );
    assert!(e.contains("killed by signal 9"), "{e}");
    // Every later call fails the same way instead of hanging.
    assert!(err_text(b.reset(&mut obs)).contains("died"));
}

#[test]
fn a_child_that_exits_mid_episode_shows_its_stderr() {
    let Some(py) = python("exiting child") else {
        return;
    };
    let mut b = start(&py, &format!("{FIXTURES}:CvcDiesAtStep-v0"), 0).unwrap();
    let mut obs = [0.0; 1];
    b.reset(&mut obs).unwrap();
    b.step(Action::Discrete(0), &mut obs).unwrap();
    b.step(Action::Discrete(0), &mut obs).unwrap();
    let e = err_text(b.step(Action::Discrete(0), &mut obs));
    assert!(e.contains("episode 1 of this environment, step 3"), "{e}");
    assert!(e.contains("exit code 3"), "{e}");
    assert!(e.contains("simulator fault: segment 7 diverged"), "{e}");
}

#[test]
fn an_exception_in_step_is_reported_and_the_child_lives_on() {
    let Some(py) = python("raising env") else {
        return;
    };
    let mut b = start(&py, &format!("{FIXTURES}:CvcRaisesAtStep-v0"), 0).unwrap();
    let mut obs = [0.0; 1];
    b.reset(&mut obs).unwrap();
    b.step(Action::Continuous(&[0.5]), &mut obs).unwrap();
    let e = err_text(b.step(Action::Continuous(&[0.5]), &mut obs));
    assert!(e.contains("RuntimeError: torque sensor offline"), "{e}");
    assert!(e.contains("step 2"), "{e}");
    b.reset(&mut obs).unwrap();
    // A malformed action never reaches the child.
    let e = err_text(b.step(Action::Continuous(&[f64::NAN]), &mut obs));
    assert!(e.contains("NaN"), "{e}");
}

#[test]
fn a_hanging_child_times_out() {
    let Some(py) = python("hanging child") else {
        return;
    };
    let opts = BridgeOptions {
        python: Some(py),
        reply_timeout: Duration::from_secs(1),
        ..BridgeOptions::default()
    };
    let mut b = GymBridge::start(&format!("{FIXTURES}:CvcSleepsInStep-v0"), 0, &opts).unwrap();
    let mut obs = [0.0; 1];
    b.reset(&mut obs).unwrap();
    let t = std::time::Instant::now();
    let e = err_text(b.step(Action::Discrete(0), &mut obs));
    assert!(e.contains("no answer in 1 s while stepping"), "{e}");
    assert!(t.elapsed() < Duration::from_secs(10));
}

#[test]
fn dropping_the_environment_reaps_the_child() {
    let Some(py) = python("child reaping") else {
        return;
    };
    let b = start(&py, "CartPole-v1", 0).unwrap();
    let pid = b.child_pid() as i32;
    // SAFETY: signal 0 only checks that the process exists.
    assert_eq!(unsafe { libc::kill(pid, 0) }, 0, "child runs");
    drop(b);
    // Reaped, not a zombie: the pid is gone (a zombie would still accept signal 0).
    assert_eq!(unsafe { libc::kill(pid, 0) }, -1);
    assert_eq!(
        std::io::Error::last_os_error().raw_os_error(),
        Some(libc::ESRCH)
    );
}

#[test]
fn a_missing_interpreter_is_named() {
    // Needs no Python: runs everywhere.
    let opts = BridgeOptions {
        python: Some(PathBuf::from("/nonexistent/cvc-test/python3")),
        ..BridgeOptions::default()
    };
    let e = err_text(GymBridge::start("CartPole-v1", 0, &opts));
    assert!(e.contains("`/nonexistent/cvc-test/python3`"), "{e}");
    assert!(e.contains("CVC_PYTHON"), "{e}");
}

#[test]
fn a_python_without_gymnasium_gets_the_pip_command() {
    let Some(py) = python("python without gymnasium") else {
        return;
    };
    // A real venv of the same interpreter with nothing installed in it.
    let dir = std::env::temp_dir().join(format!("cvc-bridge-nogym-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let ok = std::process::Command::new(&py)
        .args(["-m", "venv", "--without-pip"])
        .arg(&dir)
        .status()
        .expect("python runs");
    assert!(ok.success(), "python -m venv");
    let bare = dir.join("bin/python");
    let e = err_text(start(&bare, "CartPole-v1", 0));
    let _ = std::fs::remove_dir_all(&dir);
    assert!(e.contains("cannot import gymnasium"), "{e}");
    assert!(
        e.contains(&format!(
            "{} -m pip install \"gymnasium==1.4.0\"",
            bare.display()
        )),
        "{e}"
    );
}

/// `cvc` with `args`, `CVC_PYTHON` removed so only `--python` can name the interpreter; stdout.
fn cvc_without_env_python(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
        .args(args)
        .env_remove("CVC_PYTHON")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cvc {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cvc-bridge-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The columns of `episodes.csv` that a run's seed fixes (everything but the timings).
fn seeded_columns(run: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(run.join("agent_000/episodes.csv")).unwrap();
    text.lines()
        .map(|l| l.split(',').take(10).collect::<Vec<_>>().join(","))
        .collect()
}

#[test]
fn photonic_and_mlp_agents_train_through_the_bridge_as_on_the_native_port() {
    let Some(py) = python("photonic_and_mlp_agents_train_through_the_bridge_as_on_the_native_port")
    else {
        return;
    };
    let py = py.display().to_string();
    let circuit = concat!(env!("CARGO_MANIFEST_DIR"), "/circuits/cartpole_v1.cv");
    for (tag, policy) in [("photonic", None), ("mlp", Some("mlp:4"))] {
        let mut runs = Vec::new();
        for env in ["gym:CartPole-v1", "CartPole-v1"] {
            let out = scratch(&format!("{tag}-{}", env.replace(':', "_")));
            let out_s = out.display().to_string();
            let mut args = vec![
                "train",
                "--env",
                env,
                "--obs",
                "all",
                "--agents",
                "1",
                "--episodes",
                "6",
                "--seed",
                "3",
                "--no-progress",
                "--python",
                &py,
                "--out",
                &out_s,
            ];
            match policy {
                Some(p) => args.extend(["--policy", p]),
                None => args.push(circuit),
            }
            cvc_without_env_python(&args);
            runs.push(seeded_columns(&out));
            let _ = std::fs::remove_dir_all(&out);
        }
        assert_eq!(runs[0].len(), 7, "{tag}: a header and 6 episodes");
        // CartPole's bridged steps equal the native port's bit for bit, so the whole training
        // (actions, returns, losses) must too.
        assert_eq!(
            runs[0], runs[1],
            "{tag}: bridged training differs from native"
        );
    }
}

#[test]
fn an_mlp_agent_trains_on_a_gym_only_environment() {
    let Some(py) = python("an_mlp_agent_trains_on_a_gym_only_environment") else {
        return;
    };
    let py = py.display().to_string();
    let out = scratch("frozenlake");
    let out_s = out.display().to_string();
    cvc_without_env_python(&[
        "train",
        "--env",
        "gym:FrozenLake-v1",
        "--policy",
        "mlp:4",
        "--agents",
        "1",
        "--episodes",
        "5",
        "--seed",
        "2",
        "--no-progress",
        "--python",
        &py,
        "--out",
        &out_s,
    ]);
    let rows = seeded_columns(&out);
    assert_eq!(rows.len(), 6, "a header and 5 episodes");
    for row in &rows[1..] {
        let ret: f64 = row.split(',').nth(1).unwrap().parse().unwrap();
        assert!(
            ret == 0.0 || ret == 1.0,
            "FrozenLake returns 0 or 1, got {ret}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn cvc_env_replays_gym_ids_with_the_named_interpreter() {
    let Some(py) = python("cvc_env_replays_gym_ids_with_the_named_interpreter") else {
        return;
    };
    let py = py.display().to_string();
    let actions = "0,1,1,0,1";
    let bridged = cvc_without_env_python(&[
        "env",
        "gym:CartPole-v1",
        "--seed",
        "42",
        "--actions",
        actions,
        "--python",
        &py,
    ]);
    let native =
        cvc_without_env_python(&["env", "CartPole-v1", "--seed", "42", "--actions", actions]);
    assert_eq!(bridged.lines().count(), 6);
    assert_eq!(bridged, native);
}
