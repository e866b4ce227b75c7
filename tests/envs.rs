//! Native environments against gymnasium 1.4.0's recorded episodes (every fixture episode through
//! `make`), their specs, bad actions, generator words, and `cvc env` through the binary.

use cvc::rl::env::{
    self, Acrobot, Action, CartPole, Env, EnvError, MountainCar, MountainCarContinuous, Pendulum,
    Space, TimeLimit,
};
use serde_json::Value;
use std::process::Command;

const FIX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/gym");

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn records(id: &str) -> Vec<Value> {
    let text = std::fs::read_to_string(format!("{FIX}/{id}.jsonl")).expect("fixture");
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect()
}

/// How closely a port must follow the reference state.
#[derive(Clone, Copy)]
enum Match {
    /// Bit for bit (Python `math`, i.e. libm, on both sides).
    Exact,
    /// To this relative tolerance (numpy's SIMD sin/cos may differ from libm in the last bit).
    Relative(f64),
}

fn close(got: f64, want: f64, m: Match) -> bool {
    match m {
        Match::Exact => got.to_bits() == want.to_bits(),
        Match::Relative(tol) => got == want || (got - want).abs() <= tol * want.abs().max(1e-300),
    }
}

/// The action of step `t` of a record in the form of `space`.
fn action_values(record: &Value, t: usize) -> Vec<f64> {
    let a = &record["actions"][t];
    match a.as_array() {
        Some(_) => f64s(a),
        None => vec![a.as_f64().expect("action")],
    }
}

fn as_action<'a>(space: &Space, values: &'a [f64]) -> Action<'a> {
    match space {
        Space::Discrete(_) => Action::Discrete(values[0] as usize),
        Space::Box { .. } => Action::Continuous(values),
    }
}

/// Replay every record of `id`'s fixture on the concrete port `fresh(seed)` (checking its
/// internal state through `state`) and, in lockstep, on `env::make(id, seed, None)` (checking
/// that the registry builds the same environment). Unseeded records continue the environment
/// of the record before them. Returns (records, steps) replayed.
fn replay<E: Env + 'static>(
    id: &str,
    fresh: impl Fn(u64) -> E,
    state: impl Fn(&E) -> Vec<f64>,
    state_match: Match,
) -> (usize, usize) {
    let recs = records(id);
    let mut pair: Option<(TimeLimit<E>, Box<dyn Env>)> = None;
    let mut n_steps = 0;
    for (r, rec) in recs.iter().enumerate() {
        let tag = format!("{id} record {r}");
        assert_eq!(rec["env_id"].as_str(), Some(id), "{tag}: env_id");
        if let Some(seed) = rec["reset_seed"].as_u64() {
            let limited = TimeLimit::new(fresh(seed), None).expect("limit");
            pair = Some((limited, env::make(id, seed, None).expect("make")));
        }
        let (port, made) = pair
            .as_mut()
            .unwrap_or_else(|| panic!("{tag}: an unseeded record must follow a seeded one"));
        let spec = made.spec().clone();
        assert_eq!(
            spec.max_episode_steps,
            rec["max_episode_steps"].as_u64().map(|v| v as usize),
            "{tag}: registered limit"
        );
        let n_obs = spec.observation.value_len();
        let (mut obs, mut obs_made) = (vec![0.0; n_obs], vec![0.0; n_obs]);
        port.reset(&mut obs).expect("reset");
        made.reset(&mut obs_made).expect("reset");
        assert_eq!(obs, obs_made, "{tag}: make gives the same reset");
        let want_obs = f64s(&rec["init_obs"]);
        for k in 0..n_obs {
            assert_eq!(
                obs[k].to_bits(),
                want_obs[k].to_bits(),
                "{tag}: init obs[{k}]"
            );
        }
        let want_state = f64s(&rec["init_state"]);
        let got_state = state(port.inner());
        for (k, (&g, &w)) in got_state.iter().zip(&want_state).enumerate() {
            assert!(
                close(g, w, state_match),
                "{tag}: init state[{k}] {g:e} vs {w:e}"
            );
        }
        let steps = rec["steps"].as_u64().expect("steps") as usize;
        for t in 0..steps {
            let values = action_values(rec, t);
            let action = as_action(&spec.action, &values);
            let s = port.step(action, &mut obs).expect("step");
            let s_made = made.step(action, &mut obs_made).expect("step");
            assert_eq!(s, s_made, "{tag} t={t}: make gives the same step");
            assert_eq!(obs, obs_made, "{tag} t={t}: make gives the same obs");
            let want_obs = f64s(&rec["obs"][t]);
            for k in 0..n_obs {
                assert_eq!(
                    obs[k].to_bits(),
                    want_obs[k].to_bits(),
                    "{tag} t={t}: obs[{k}] {} vs {}",
                    obs[k],
                    want_obs[k]
                );
            }
            let want_state = f64s(&rec["state"][t]);
            let got_state = state(port.inner());
            for (k, (&g, &w)) in got_state.iter().zip(&want_state).enumerate() {
                assert!(
                    close(g, w, state_match),
                    "{tag} t={t}: state[{k}] {g:e} vs {w:e}"
                );
            }
            let want_reward = rec["rewards"][t].as_f64().expect("reward");
            assert_eq!(
                s.reward.to_bits(),
                want_reward.to_bits(),
                "{tag} t={t}: reward {} vs {want_reward}",
                s.reward
            );
            assert_eq!(
                s.terminated,
                rec["terminated"][t].as_bool().expect("terminated"),
                "{tag} t={t}: terminated"
            );
            assert_eq!(
                s.truncated,
                rec["truncated"][t].as_bool().expect("truncated"),
                "{tag} t={t}: truncated"
            );
            n_steps += 1;
        }
    }
    (recs.len(), n_steps)
}

#[test]
fn cartpole_v1_replays_gymnasium_bit_for_bit() {
    let (n, steps) = replay(
        "CartPole-v1",
        CartPole::v1,
        |e| e.state.to_vec(),
        Match::Exact,
    );
    assert_eq!(n, 10);
    assert!(steps > 500, "{steps} steps");
}

#[test]
fn cartpole_v0_replays_gymnasium_bit_for_bit() {
    let (n, steps) = replay(
        "CartPole-v0",
        CartPole::v0,
        |e| e.state.to_vec(),
        Match::Exact,
    );
    assert_eq!(n, 10);
    assert!(steps > 500, "{steps} steps");
}

#[test]
fn mountain_car_replays_gymnasium_bit_for_bit() {
    let (n, steps) = replay(
        "MountainCar-v0",
        MountainCar::v0,
        |e| e.state.to_vec(),
        Match::Exact,
    );
    assert_eq!(n, 10);
    assert!(steps > 1500, "{steps} steps");
}

#[test]
fn mountain_car_continuous_replays_gymnasium_bit_for_bit() {
    let (n, steps) = replay(
        "MountainCarContinuous-v0",
        MountainCarContinuous::v0,
        |e| e.state.to_vec(),
        Match::Exact,
    );
    assert_eq!(n, 10);
    assert!(steps > 1500, "{steps} steps");
}

#[test]
fn acrobot_replays_gymnasium_to_1e_12() {
    let (n, steps) = replay(
        "Acrobot-v1",
        Acrobot::v1,
        |e| e.state.to_vec(),
        Match::Relative(1e-12),
    );
    assert_eq!(n, 10);
    assert!(steps > 1300, "{steps} steps");
}

#[test]
fn pendulum_replays_gymnasium_to_1e_12() {
    let (n, steps) = replay(
        "Pendulum-v1",
        Pendulum::v1,
        |e| e.state.to_vec(),
        Match::Relative(1e-12),
    );
    assert_eq!(n, 10);
    assert!(steps > 1500, "{steps} steps");
}

// ---------------------------------------------------------------- specs

fn f32s(values: &[f64]) -> Vec<f64> {
    values.iter().map(|&v| f64::from(v as f32)).collect()
}

fn symmetric_box(high: &[f64]) -> Space {
    let high = f32s(high);
    Space::Box {
        low: high.iter().map(|v| -v).collect(),
        high,
    }
}

#[test]
fn specs_carry_gymnasium_spaces_limits_and_thresholds() {
    let inf = f64::INFINITY;
    // (id, observation, action, registered limit, reward threshold), from gymnasium 1.4.0's
    // classic_control sources and registrations.
    let want = [
        (
            "CartPole-v1",
            symmetric_box(&[
                4.8,
                inf,
                2.0 * (12.0 * 2.0 * std::f64::consts::PI / 360.0),
                inf,
            ]),
            Space::Discrete(2),
            500,
            Some(475.0),
        ),
        (
            "CartPole-v0",
            symmetric_box(&[
                4.8,
                inf,
                2.0 * (12.0 * 2.0 * std::f64::consts::PI / 360.0),
                inf,
            ]),
            Space::Discrete(2),
            200,
            Some(195.0),
        ),
        (
            "Acrobot-v1",
            symmetric_box(&[1.0, 1.0, 1.0, 1.0, 12.566370614359172, 28.274333882308138]),
            Space::Discrete(3),
            500,
            Some(-100.0),
        ),
        (
            "MountainCar-v0",
            Space::Box {
                low: f32s(&[-1.2, -0.07]),
                high: f32s(&[0.6, 0.07]),
            },
            Space::Discrete(3),
            200,
            Some(-110.0),
        ),
        (
            "MountainCarContinuous-v0",
            Space::Box {
                low: f32s(&[-1.2, -0.07]),
                high: f32s(&[0.6, 0.07]),
            },
            Space::Box {
                low: vec![-1.0],
                high: vec![1.0],
            },
            999,
            Some(90.0),
        ),
        (
            "Pendulum-v1",
            symmetric_box(&[1.0, 1.0, 8.0]),
            Space::Box {
                low: vec![-2.0],
                high: vec![2.0],
            },
            200,
            None,
        ),
    ];
    let ids: Vec<&str> = want.iter().map(|w| w.0).collect();
    assert_eq!(env::native_ids(), &ids[..]);
    for (id, observation, action, limit, threshold) in want {
        let e = env::make(id, 0, None).expect("make");
        let s = e.spec();
        assert_eq!(s.id, id);
        assert_eq!(s.observation, observation, "{id} observation space");
        assert_eq!(s.action, action, "{id} action space");
        assert_eq!(s.max_episode_steps, Some(limit), "{id} limit");
        assert_eq!(s.reward_threshold, threshold, "{id} threshold");
    }
}

#[test]
fn a_time_limit_override_truncates_there_and_zero_is_refused() {
    let mut e = env::make("MountainCar-v0", 3, Some(7)).expect("make");
    assert_eq!(e.spec().max_episode_steps, Some(7));
    let mut obs = vec![0.0; 2];
    e.reset(&mut obs).expect("reset");
    for t in 1..=7 {
        let s = e.step(Action::Discrete(1), &mut obs).expect("step");
        assert_eq!(s.truncated, t == 7, "step {t}");
    }
    // The count restarts with the episode.
    e.reset(&mut obs).expect("reset");
    let s = e.step(Action::Discrete(1), &mut obs).expect("step");
    assert!(!s.truncated);
    match env::make("Pendulum-v1", 0, Some(0)) {
        Err(EnvError::Invalid { reason, .. }) => assert!(reason.contains("max_episode_steps")),
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("a zero limit must be refused"),
    }
}

#[test]
fn unknown_ids_list_the_known_ones() {
    let Err(e) = env::make("CartPole-v9", 0, None) else {
        panic!("CartPole-v9 must be unknown");
    };
    let msg = e.to_string();
    assert!(matches!(e, EnvError::UnknownId { .. }), "{msg}");
    for id in env::native_ids() {
        assert!(msg.contains(id), "{msg} lacks {id}");
    }
}

// ---------------------------------------------------------------- actions

fn reset(id: &str, seed: u64) -> (Box<dyn Env>, Vec<f64>) {
    let mut e = env::make(id, seed, None).expect("make");
    let mut obs = vec![0.0; e.spec().observation.value_len()];
    e.reset(&mut obs).expect("reset");
    (e, obs)
}

#[test]
fn bad_actions_are_errors_and_leave_the_state_alone() {
    let bad: [(&str, Vec<f64>, bool); 9] = [
        ("CartPole-v1", vec![2.0], true),
        ("CartPole-v1", vec![0.5], false),
        ("Acrobot-v1", vec![3.0], true),
        ("MountainCar-v0", vec![0.0, 1.0], false),
        ("MountainCarContinuous-v0", vec![], false),
        ("MountainCarContinuous-v0", vec![0.5, 0.5], false),
        ("MountainCarContinuous-v0", vec![f64::NAN], false),
        ("Pendulum-v1", vec![f64::NAN], false),
        ("Pendulum-v1", vec![1.0], true),
    ];
    for (id, values, as_discrete) in bad {
        let (mut e, _) = reset(id, 11);
        let (mut twin, _) = reset(id, 11);
        let action = if as_discrete {
            Action::Discrete(values[0] as usize)
        } else {
            Action::Continuous(&values)
        };
        let mut obs = vec![0.0; e.spec().observation.value_len()];
        match e.step(action, &mut obs) {
            Err(EnvError::BadAction { id: got, reason }) => {
                assert_eq!(got, id);
                assert!(!reason.is_empty());
            }
            other => panic!("{id} {action:?}: expected a bad-action error, got {other:?}"),
        }
        // The refused action changed nothing: the next good step matches a twin's.
        let good = match e.spec().action {
            Space::Discrete(_) => vec![1.0],
            Space::Box { .. } => vec![0.25],
        };
        let good_action = match e.spec().action {
            Space::Discrete(_) => Action::Discrete(1),
            Space::Box { .. } => Action::Continuous(&good),
        };
        let mut obs_twin = obs.clone();
        let s = e.step(good_action, &mut obs).expect("step");
        let s_twin = twin.step(good_action, &mut obs_twin).expect("step");
        assert_eq!((s, &obs), (s_twin, &obs_twin), "{id}");
    }
    // A wrong-length observation buffer is an error too.
    let (mut e, _) = reset("CartPole-v1", 0);
    let mut short = vec![0.0; 3];
    assert!(e.step(Action::Discrete(0), &mut short).is_err());
}

#[test]
fn out_of_bound_torques_are_clipped_as_gymnasium_clips_them() {
    // Pendulum clips before the dynamics and the cost: 5 and +inf act as 2, -3 as -2.
    for (wild, bound) in [(5.0, 2.0), (f64::INFINITY, 2.0), (-3.0, -2.0)] {
        let (mut a, mut obs_a) = reset("Pendulum-v1", 4);
        let (mut b, mut obs_b) = reset("Pendulum-v1", 4);
        let sa = a
            .step(Action::Continuous(&[wild]), &mut obs_a)
            .expect("step");
        let sb = b
            .step(Action::Continuous(&[bound]), &mut obs_b)
            .expect("step");
        assert_eq!((sa, &obs_a), (sb, &obs_b), "torque {wild}");
    }
    // MountainCarContinuous clips the force (3 and 7 both push with the bound) but charges the
    // unclipped action, 0.1 a^2.
    let (mut a, mut obs_a) = reset("MountainCarContinuous-v0", 4);
    let (mut b, mut obs_b) = reset("MountainCarContinuous-v0", 4);
    let sa = a
        .step(Action::Continuous(&[3.0]), &mut obs_a)
        .expect("step");
    let sb = b
        .step(Action::Continuous(&[7.0]), &mut obs_b)
        .expect("step");
    assert_eq!(obs_a, obs_b);
    assert_eq!(sa.reward, -(9.0 * 0.1));
    assert_eq!(sb.reward, -(49.0 * 0.1));
}

// ---------------------------------------------------------------- generator words

#[test]
fn rng_words_round_trip_between_episodes() {
    for id in env::native_ids() {
        let (mut a, _) = reset(id, 21);
        let words = a.rng_words();
        let mut b = env::make(id, 999, None).expect("make");
        b.set_rng_words(&words).expect("restore");
        assert_eq!(b.rng_words(), words, "{id}");
        let n = a.spec().observation.value_len();
        let (mut oa, mut ob) = (vec![0.0; n], vec![0.0; n]);
        for _ in 0..3 {
            a.reset(&mut oa).expect("reset");
            b.reset(&mut ob).expect("reset");
            assert_eq!(oa, ob, "{id}: restored generator gives the same resets");
        }
        assert!(b.set_rng_words(&words[..3]).is_err(), "{id}: short words");
        let mut even = words.clone();
        even[3] &= !1;
        assert!(b.set_rng_words(&even).is_err(), "{id}: even increment");
    }
}

// ---------------------------------------------------------------- cvc env

fn cvc_env(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cvc"))
        .arg("env")
        .args(args)
        .output()
        .expect("run cvc")
}

fn action_text(rec: &Value, t: usize) -> String {
    action_values(rec, t)
        .iter()
        .map(|v| match rec["actions"][t].as_array() {
            Some(_) => format!("{v:?}"),
            None => format!("{}", *v as u64),
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// The printed lines of `cvc env` against a record: the reset line holds only `obs`, each step
/// line obs, reward and flags, all to the bit.
fn check_lines(stdout: &[u8], rec: &Value, tag: &str) {
    let text = std::str::from_utf8(stdout).expect("utf8");
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    let steps = rec["steps"].as_u64().expect("steps") as usize;
    assert_eq!(lines.len(), steps + 1, "{tag}: one line per reset and step");
    let reset = lines[0].as_object().expect("object");
    assert_eq!(
        reset.keys().collect::<Vec<_>>(),
        ["obs"],
        "{tag}: reset line"
    );
    let bits = |v: &Value| -> Vec<u64> { f64s(v).iter().map(|x| x.to_bits()).collect() };
    assert_eq!(
        bits(&lines[0]["obs"]),
        bits(&rec["init_obs"]),
        "{tag}: reset"
    );
    for t in 0..steps {
        let l = &lines[t + 1];
        assert_eq!(bits(&l["obs"]), bits(&rec["obs"][t]), "{tag} t={t}: obs");
        assert_eq!(
            l["reward"].as_f64().map(f64::to_bits),
            rec["rewards"][t].as_f64().map(f64::to_bits),
            "{tag} t={t}: reward"
        );
        assert_eq!(l["terminated"], rec["terminated"][t], "{tag} t={t}");
        assert_eq!(l["truncated"], rec["truncated"][t], "{tag} t={t}");
    }
}

#[test]
fn cvc_env_prints_the_reference_episodes() {
    let dir = std::env::temp_dir().join(format!("cvc-envs-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    for (i, id) in env::native_ids().iter().enumerate() {
        // The first record of each file: seeded, and the longest kept episode in most.
        let rec = &records(id)[0];
        let seed = rec["reset_seed"].as_u64().expect("seeded").to_string();
        let steps = rec["steps"].as_u64().expect("steps") as usize;
        let actions: Vec<String> = (0..steps).map(|t| action_text(rec, t)).collect();
        // Alternate between the two ways of passing actions.
        let out = if i % 2 == 0 {
            cvc_env(&[id, "--seed", &seed, "--actions", &actions.join(",")])
        } else {
            let path = dir.join(format!("{id}.actions"));
            let body = format!("# {id}, seed {seed}\n{}\n", actions.join("\n"));
            std::fs::write(&path, body).expect("write actions");
            cvc_env(&[
                id,
                "--seed",
                &seed,
                "--actions-file",
                path.to_str().expect("path"),
            ])
        };
        assert!(
            out.status.success(),
            "{id}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        check_lines(&out.stdout, rec, id);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cvc_env_reports_malformed_actions_with_their_position() {
    let cases: [(&[&str], &str); 5] = [
        (&["CartPole-v1", "--actions", "0,1,x"], "action 3 of 3"),
        (&["CartPole-v1", "--actions", "0,2"], "Discrete(2)"),
        (
            &["Pendulum-v1", "--actions", "0.5,nan"],
            "not a finite number",
        ),
        (&["Pendulum-v1", "--actions", "0.5,1 2"], "action 2 of 2"),
        (&["Cartpole-v1"], "CartPole-v1"),
    ];
    for (args, needle) in cases {
        let out = cvc_env(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} must fail");
        assert!(err.contains(needle), "{args:?}: `{needle}` not in {err}");
        assert!(out.stdout.is_empty(), "{args:?}: nothing printed on error");
    }
    let path = std::env::temp_dir().join(format!("cvc-envs-bad-{}.actions", std::process::id()));
    std::fs::write(&path, "# torques\n0.5\n\nfast\n").expect("write");
    let out = cvc_env(&[
        "Pendulum-v1",
        "--actions-file",
        path.to_str().expect("path"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains(&format!("{}:4", path.display())),
        "line number missing: {err}"
    );
    std::fs::remove_file(&path).ok();
}
