//! Helpers shared by the sweep tests (tests/sweep.rs, tests/sweep_ray.rs): a command's
//! success, a CSV without its measured column, and the small sweep file both run.

use std::path::Path;
use std::process::Output;

/// `out`, after asserting the command succeeded (its stdout and stderr in the message).
pub fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "command failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A CSV without its last column (CPU seconds: a measurement, not a result).
pub fn without_cpu(path: &Path) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string() + "\n")
        .collect()
}

/// A 2 x 2 grid (environment x actor learning rate) x 2 seeds of small MLP runs.
pub fn tiny_spec(episodes: usize) -> String {
    format!(
        r#"
name = "tiny"
seeds = 2

[base]
policy = "mlp:4"
episodes = {episodes}
seed = 3
checkpoint_every = 5

[[axis]]
key = "env"
values = ["CartPole-v0", "CartPole-v1"]

[[axis]]
key = "actor_lr"
values = [0.01, 0.02]
"#
    )
}
