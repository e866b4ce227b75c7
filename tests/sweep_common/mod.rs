//! Helpers shared by the sweep tests (tests/sweep.rs, tests/sweep_ray.rs): a command's
//! success, and a CSV without its measured column.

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
