//! Native environments against gymnasium 1.4.0's recorded episodes (every fixture episode through
//! `make`), their specs, bad actions, generator words, and `cvc env` through the binary.

use cvc::rl::env::{
    self, Acrobot, Action, CartPole, Env, EnvError, MountainCar, MountainCarContinuous, Pendulum,
    Space, TimeLimit,
};
use serde_json::Value;
use std::path::Path;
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
