//! Criterion benchmark of the gymnasium bridge's per-step cost against the native CartPole-v1
//! step: the same random-action loop (resetting at each episode end) on `CartPole-v1` and on
//! `gym:CartPole-v1` (the real gymnasium in a child process, `CVC_PYTHON`).
//!
//!   CVC_PYTHON=/path/to/venv/bin/python cargo bench --bench bridge
//!
//! Without `CVC_PYTHON` only the native step is measured, with a notice.

use criterion::{criterion_group, criterion_main, Criterion};
use cvc::rl::env::bridge::{BridgeOptions, GymBridge};
use cvc::rl::env::{make, Action, Env};
use cvc::rl::seed::Pcg64;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

/// One step with a random action; a finished episode is reset inside the measured call (a
/// trainer pays the reset too, once per episode).
fn step_loop(env: &mut dyn Env, g: &mut Pcg64, obs: &mut [f64]) {
    let a = (g.next_u64() & 1) as usize;
    let s = env.step(Action::Discrete(a), obs).expect("step");
    if s.terminated || s.truncated {
        env.reset(obs).expect("reset");
    }
    black_box(&obs);
}

fn bench_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("env_step");
    group.measurement_time(Duration::from_secs(5));
    let mut obs = [0.0; 4];

    let mut native = make("CartPole-v1", 0, None).expect("native CartPole-v1");
    native.reset(&mut obs).expect("reset");
    let mut g = Pcg64::from_seed(1);
    group.bench_function("native CartPole-v1", |b| {
        b.iter(|| step_loop(native.as_mut(), &mut g, &mut obs))
    });

    match std::env::var_os("CVC_PYTHON") {
        Some(p) if !p.is_empty() => {
            let opts = BridgeOptions {
                python: Some(PathBuf::from(p)),
                ..BridgeOptions::default()
            };
            let mut bridged = GymBridge::start("CartPole-v1", 0, &opts).expect("bridge starts");
            bridged.reset(&mut obs).expect("reset");
            let mut g = Pcg64::from_seed(1);
            group.bench_function("gym:CartPole-v1 (bridge)", |b| {
                b.iter(|| step_loop(&mut bridged, &mut g, &mut obs))
            });
        }
        _ => eprintln!(
            "skipped: CVC_PYTHON not set (the bridged step needs a Python with gymnasium==1.4.0)"
        ),
    }
    group.finish();
}

criterion_group!(benches, bench_steps);
criterion_main!(benches);
