//! Criterion benchmarks of the native environments: the cost of one `step` through the
//! registry's `Box<dyn Env>` (time limit included), resetting when an episode ends.

use criterion::{criterion_group, criterion_main, Criterion};
use cvc::rl::env::{self, Action, Space};
use std::hint::black_box;
use std::time::Duration;

/// ns per step of each native id, under a fixed cycle of actions covering the action space.
fn steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("env_step");
    for id in env::native_ids() {
        let mut e = env::make(id, 0, None).expect("native id");
        let mut obs = vec![0.0; e.spec().observation.value_len()];
        e.reset(&mut obs).expect("reset");
        let n_actions = match e.spec().action {
            Space::Discrete(n) => n,
            Space::Box { .. } => 0,
        };
        // Continuous actions sweep past both bounds, so clipping is part of the cost.
        let torques: Vec<[f64; 1]> = (0..16).map(|i| [-3.0 + 0.4 * i as f64]).collect();
        let mut t = 0usize;
        group.bench_function(*id, |b| {
            b.iter(|| {
                t = t.wrapping_add(1);
                let action = if n_actions > 0 {
                    Action::Discrete(t % n_actions)
                } else {
                    Action::Continuous(&torques[t % torques.len()])
                };
                let s = e.step(black_box(action), &mut obs).expect("step");
                if s.terminated || s.truncated {
                    e.reset(&mut obs).expect("reset");
                }
                black_box(&obs);
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2));
    targets = steps
}
criterion_main!(benches);
