//! `cvc sweep run --engine ray` on a real local Ray cluster (`ray start --head` on 127.0.0.1,
//! two CPUs): one trial's `cvc train` is killed mid-run on its worker, the driver resumes it
//! from its checkpoint, and the merged results equal the local engine's bit for bit. Needs
//! `CVC_RAY_PYTHON`, a Python with `ray==2.52.1` (`.ci/run` makes one); skipped with a notice
//! without it. The cluster is stopped at the end, also when the test fails.
//!
//! Ray publishes its services on the machine's primary interface whatever `--node-ip-address`
//! says, so the test runs only where the loopback is the sole network interface: a private
//! network namespace (`unshare -n`, as `.ci/run` does), where every socket is on 127.0.0.1.
//! Elsewhere it is skipped with a notice; `CVC_REQUIRE_RAY=1` turns a skip into a failure.

mod sweep_common;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use sweep_common::{ok, tiny_spec, without_cpu};

const CVC: &str = env!("CARGO_BIN_EXE_cvc");

fn ray_python() -> Option<PathBuf> {
    let py = PathBuf::from(std::env::var_os("CVC_RAY_PYTHON")?);
    let ok = Command::new(&py)
        .args(["-c", "import ray"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    ok.then_some(py)
}

/// One line on the process's stderr in a single write, past the test harness's capture, so a
/// skip shows in a passing run.
fn notice(line: &str) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{line}\n").as_bytes());
}

/// The first network interface other than the loopback in this process's network namespace
/// (`/proc/net/dev` is per namespace; `/sys/class/net` shows the host's unless remounted).
fn non_loopback_interface() -> Option<String> {
    let table = std::fs::read_to_string("/proc/net/dev").ok()?;
    table
        .lines()
        .skip(2)
        .filter_map(|line| {
            line.split_once(':')
                .map(|(name, _)| name.trim().to_string())
        })
        .find(|name| name != "lo")
}

/// `ray stop` when dropped: the cluster never outlives the test.
struct Cluster {
    ray: PathBuf,
    temp: PathBuf,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(&self.ray)
            .args(["stop", "--force"])
            .env("RAY_USAGE_STATS_ENABLED", "0")
            .output();
        let _ = std::fs::remove_dir_all(&self.temp);
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port on 127.0.0.1")
}

/// A `cvc train` started by a Ray worker (its working directory is the driver's scratch
/// directory) that has written a checkpoint but not finished.
fn ray_trial_mid_run() -> Option<i32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<&[u8]> = cmd.split(|&b| b == 0).collect();
        if args.first() != Some(&CVC.as_bytes()) || args.get(1) != Some(&&b"train"[..]) {
            continue;
        }
        let Ok(cwd) = std::fs::read_link(entry.path().join("cwd")) else {
            continue;
        };
        let in_ray = cwd
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("cvc-ray-trial-"));
        let run = cwd.join("run");
        if in_ray
            && run.join("agent_000/checkpoint.json").exists()
            && !run.join("summary.json").exists()
        {
            return Some(pid);
        }
    }
    None
}

#[test]
fn a_ray_sweep_with_a_killed_worker_equals_the_local_engine() {
    let required = std::env::var_os("CVC_REQUIRE_RAY").is_some_and(|v| v == "1");
    let Some(python) = ray_python() else {
        assert!(
            !required,
            "CVC_REQUIRE_RAY=1 but CVC_RAY_PYTHON has no importable ray"
        );
        notice(
            "notice: skipping the Ray engine test: set CVC_RAY_PYTHON to a Python with \
             ray==2.52.1 (.ci/run makes target/ray-venv)",
        );
        return;
    };
    if let Some(other) = non_loopback_interface() {
        assert!(
            !required,
            "CVC_REQUIRE_RAY=1 but the interface `{other}` is up here"
        );
        notice(&format!(
            "notice: skipping the Ray engine test: the network interface `{other}` exists, and \
             Ray would publish the cluster on it; run the test in a private network namespace: \
             unshare -n sh -c 'ip link set lo up && cargo test --release --test sweep_ray'"
        ));
        return;
    }
    let ray = python.with_file_name("ray");
    let d = std::env::temp_dir().join(format!("cvc-sweep-ray-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch");
    std::fs::write(d.join("tiny.toml"), tiny_spec(150)).expect("spec");
    let port = free_port();
    let temp = PathBuf::from(format!("/tmp/cvc-ray-{}", std::process::id()));
    let cluster = Cluster {
        ray: ray.clone(),
        temp: temp.clone(),
    };
    ok(Command::new(&ray)
        .args([
            "start",
            "--head",
            "--node-ip-address=127.0.0.1",
            &format!("--port={port}"),
            "--num-cpus=2",
            "--include-dashboard=false",
            "--disable-usage-stats",
            "--object-store-memory=100000000",
            &format!("--temp-dir={}", temp.display()),
        ])
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .output()
        .expect("ray start"));
    ok(Command::new(CVC)
        .args([
            "sweep",
            "run",
            "tiny.toml",
            "--dir",
            "local",
            "--workers",
            "2",
        ])
        .current_dir(&d)
        .output()
        .expect("local sweep"));
    let engine = Command::new(CVC)
        .args([
            "sweep",
            "run",
            "tiny.toml",
            "--dir",
            "ray",
            "--engine",
            "ray",
            "--ray-address",
            &format!("127.0.0.1:{port}"),
            "--ray-python",
        ])
        .arg(&python)
        .current_dir(&d)
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("ray sweep");
    let start = Instant::now();
    let killed = loop {
        if let Some(pid) = ray_trial_mid_run() {
            // SAFETY: sends SIGKILL to one cvc process this test's sweep started.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            break true;
        }
        if start.elapsed() > Duration::from_secs(240) {
            break false;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let out = engine.wait_with_output().expect("ray sweep ends");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "the Ray sweep failed:\n{err}");
    assert!(killed, "no Ray trial was caught mid-run:\n{err}");
    assert!(
        err.contains("retry ") && err.contains("killed by signal 9") && err.contains("resume "),
        "the killed trial was retried from its checkpoint:\n{err}"
    );
    for f in ["merged/table.csv", "merged/agents.csv"] {
        assert_eq!(
            without_cpu(&d.join("local").join(f)),
            without_cpu(&d.join("ray").join(f)),
            "{f}: Ray vs local engine"
        );
    }
    drop(cluster);
    let _ = std::fs::remove_dir_all(&d);
}
