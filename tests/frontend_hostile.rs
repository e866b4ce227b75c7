//! Hostile front-end inputs: nesting deep enough to exhaust a recursive walker, constants
//! that overflow to infinity, invisible characters and integers out of range. Each must get
//! a coded diagnostic with a place, never a crash or a silent NaN.

use cvc::{check_source, Options};

/// (exit code, stderr) of the `cvc` binary; a crash (signal) reads as -1.
fn cvc(args: &[&str]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run cvc");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Writes `text` to a fresh file of the test's own temporary directory.
fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("cvc-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write");
    path
}

/// The messages of a source's diagnostics with the given code.
fn messages(src: &str, code: &str) -> Vec<String> {
    check_source("hostile.cv", src, &Options::default())
        .diagnostics
        .iter()
        .filter(|d| d.code == code)
        .map(|d| d.message.clone())
        .collect()
}

fn nested_loops(depth: usize) -> String {
    let mut s = String::from("name deep\nversion 1.0\ntarget fock (cutoff_dim=3)\n");
    for i in 0..depth {
        s.push_str(&"    ".repeat(i));
        s.push_str(&format!("for int i{i} in 0:1\n"));
    }
    s.push_str(&"    ".repeat(depth));
    s.push_str("Dgate(0.1) | 0\n");
    s
}

#[test]
fn five_thousand_nested_loops_get_e0302_in_check_lower_and_run() {
    let path = temp_file("deep_for.cv", &nested_loops(5000));
    let path = path.to_str().expect("utf-8 path");
    for command in ["check", "lower", "run"] {
        let (rc, stderr) = cvc(&[command, path]);
        assert_eq!(rc, 1, "`cvc {command}` on 5000 nested loops: {stderr:.300}");
        assert!(
            stderr.contains("[E0302]") && stderr.contains("nested more than 64 deep"),
            "`cvc {command}`: {stderr:.300}"
        );
    }
}

#[test]
fn nesting_just_past_the_lowering_limit_keeps_its_lowering_message() {
    // 17..=64 levels parse; lowering refuses them with its own bound of 16
    let found = messages(&nested_loops(40), "E0302");
    assert_eq!(
        found,
        vec!["loops and defs are nested more than 16 deep".to_string()]
    );
}

#[test]
fn deepest_expressions_a_line_can_hold_check_without_a_crash() {
    // the 4000-token line limit bounds expression depth; these are the deepest it allows
    let cases = [
        (
            "parens.cv",
            format!("{}1{}", "(".repeat(1995), ")".repeat(1995)),
        ),
        ("minus.cv", format!("{}1", "-".repeat(3990))),
        ("power.cv", vec!["1"; 1995].join("**")),
        (
            "calls.cv",
            format!("{}0{}", "sin(".repeat(1300), ")".repeat(1300)),
        ),
    ];
    for (name, value) in cases {
        let text = format!("name deep\nversion 1.0\nfloat a = {value}\nRgate(a) | 0\n");
        let path = temp_file(name, &text);
        let (rc, stderr) = cvc(&["check", path.to_str().expect("utf-8 path")]);
        assert_eq!(rc, 0, "{name}: {stderr:.300}");
    }
}

#[test]
fn non_finite_constants_are_e0211() {
    for (src, what) in [
        ("float a = 1/0\n", "division by zero"),
        ("float a = 0**-1\n", "zero to a negative power"),
        ("float a = 1e308*10\n", "overflow"),
        ("float a = exp(1000)\n", "function overflow"),
        ("float a = log(0)\n", "log of zero"),
        ("complex z = (1+1j)/0\n", "complex division by zero"),
        ("Rgate(1e400) | 0\n", "literal beyond the float range"),
        (
            "param p ~ const(1e400)\noutput o = mean(X(0))\n",
            "initialiser",
        ),
    ] {
        let src = format!("name bad\nversion 1.0\n{src}");
        assert!(
            !messages(&src, "E0211").is_empty(),
            "{what}: no E0211 for {src:?}"
        );
    }
    // finite values just inside the range stay accepted
    assert!(messages("name ok\nversion 1.0\nfloat a = 1e308*1.5\n", "E0211").is_empty());
}

#[test]
fn invisible_characters_are_named() {
    let bom = messages("\u{feff}name bad\nversion 1.0\n", "E0102");
    assert_eq!(bom, vec!["unexpected character U+FEFF (a byte-order mark)"]);
    let nul = messages("name bad\nversion 1.0\nRgate(0.1)\0 | 0\n", "E0102");
    assert_eq!(nul, vec!["unexpected character U+0000 (a NUL byte)"]);
    let visible = messages("name bad\nversion 1.0\nRgate(0.1) $ | 0\n", "E0102");
    assert_eq!(visible, vec!["unexpected character `$`"]);
}

#[test]
fn an_integer_beyond_the_int_range_says_so() {
    let found = messages(
        "name bad\nversion 1.0\nint n = 99999999999999999999\n",
        "E0205",
    );
    assert_eq!(
        found,
        vec!["`99999999999999999999` is out of the range of `int`"]
    );
    let fractional = messages("name bad\nversion 1.0\nint n = 2.5\n", "E0205");
    assert_eq!(fractional, vec!["`2.5` is not an integer"]);
}

#[test]
fn silent_redefinitions_are_reported() {
    let header = "name bad\nversion 1.0\ntarget fock (cutoff_dim=3)\n";
    let cases = [
        (
            "def f(a) | m\n    Rgate(a) | m\ndef f(a) | m\n    Dgate(a) | m\nf(0.1) | 0\n",
            "E0202",
            "`def f` is defined twice",
        ),
        (
            "def f(a, a) | m\n    Rgate(a) | m\nf(0.1, 0.2) | 0\n",
            "E0202",
            "`a` names two parameters of `def f`",
        ),
        (
            "for int i in 0:2\n    float i = 0.5\n    Rgate(i) | 0\n",
            "E0202",
            "`i` is already declared in this block",
        ),
        ("output o = []\n", "E0206", "output `o` has no elements"),
    ];
    for (body, code, message) in cases {
        let src = format!("{header}{body}");
        assert_eq!(messages(&src, code), vec![message.to_string()], "{body}");
    }
    let repeated =
        "name bad\nversion 1.0\ntarget fock (cutoff_dim=3, cutoff_dim=5)\nRgate(0.1) | 0\n";
    assert_eq!(
        messages(repeated, "E0223"),
        vec!["option `cutoff_dim` is given twice".to_string()]
    );
    // a loop body's declaration seen again in the next iteration is not a redefinition
    let fresh = format!("{header}for int i in 0:3\n    float x = i * 0.1\n    Rgate(x) | 0\n");
    assert!(messages(&fresh, "E0202").is_empty());
}

/// A chain of `n` lets, each using the one before `uses` times (`uses = 2` doubles the
/// inlined size per line), a gate and an output on the last.
fn let_chain(n: usize, squared: bool) -> String {
    let mut src = String::from(
        "name chain\nversion 1.0\ntarget fock (cutoff_dim=3)\nparam th ~ const(0.3)\nlet a0 = th\n",
    );
    for i in 1..n {
        let p = i - 1;
        if squared {
            src.push_str(&format!("let a{i} = a{p} * a{p} * 0.5 + 0.25\n"));
        } else {
            src.push_str(&format!("let a{i} = a{p} * 0.99999 + th * 0.00002\n"));
        }
    }
    let last = n - 1;
    src.push_str(&format!("Rgate(a{last}) | 0\noutput o = a{last}\n"));
    src
}

/// `outputs.o[0]` and, for `grad`, `jacobian.o.th[0][0]` of the `cvc` binary's JSON.
fn run_json(cmd: &str, path: &str) -> (f64, Option<f64>) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
        .args([cmd, path, "--format", "json"])
        .output()
        .expect("run cvc");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{cmd}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let o = v["outputs"]["o"][0].as_f64().expect("output o");
    (o, v["jacobian"]["o"]["th"][0][0].as_f64())
}

#[test]
fn a_100000_let_chain_checks_runs_and_differentiates() {
    // lets are shared nodes, not inlined copies: a chain each line of which uses the line
    // before twice (2^100000 terms inlined) checks with no error, and `run`/`grad`, `lower`
    // and `fmt` walk it without exhausting the stack
    for squared in [true, false] {
        let n = 100_000;
        let src = let_chain(n, squared);
        let checked = check_source("chain.cv", &src, &Options::default());
        assert!(
            checked.diagnostics.iter().all(|d| !d.is_error()),
            "{:?}",
            checked.diagnostics.first().map(|d| &d.message)
        );
        let file = temp_file(&format!("chain_{squared}.cv"), &src);
        let path = file.to_str().expect("utf-8 path");
        // the recurrence and its derivative in plain f64, in the order of operations of the
        // tape (the value bit for bit; the gradient sums 100,000 rounded terms)
        let (mut a, mut g) = (0.3f64, 1.0f64);
        for _ in 1..n {
            if squared {
                (a, g) = (a * a * 0.5 + 0.25, a * g);
            } else {
                (a, g) = (a * 0.99999 + 0.3 * 0.00002, g * 0.99999 + 0.00002);
            }
        }
        let (run, _) = run_json("run", path);
        assert_eq!(run.to_bits(), a.to_bits(), "run: {run} vs {a}");
        let (out, jac) = run_json("grad", path);
        assert_eq!(out.to_bits(), a.to_bits());
        let jac = jac.expect("jacobian");
        assert!(
            (jac - g).abs() <= 1e-9 * g.abs().max(1e-300),
            "grad {jac} vs forward derivative {g}"
        );
        for cmd in [&["lower", path][..], &["fmt", "--check", path][..]] {
            let (code, err) = cvc(cmd);
            assert!(code == 0 || code == 1, "{cmd:?} crashed: {err}");
        }
    }
}

#[test]
fn rendering_many_diagnostics_shows_the_first_and_counts_the_rest() {
    let mut src = String::from("name errors\nversion 1.0\n");
    // 99,000 operations: within the unroll limit of 100,000
    for i in 0..99_000 {
        src.push_str(&format!("Rgate(b{i}) | 0\n"));
    }
    let checked = check_source("errors.cv", &src, &Options::default());
    let unknown = checked
        .diagnostics
        .iter()
        .filter(|d| d.code == "E0201")
        .count();
    assert_eq!(unknown, 99_000);
    let shown = cvc::diag::render::render_all(
        &checked.diagnostics,
        &checked.sources,
        false,
        cvc::diag::render::MAX_RENDERED,
    );
    assert_eq!(
        shown.matches("[E0201]").count(),
        cvc::diag::render::MAX_RENDERED
    );
    let rest = checked.diagnostics.len() - cvc::diag::render::MAX_RENDERED;
    assert!(
        shown.contains(&format!("... and {rest} more diagnostics not shown")),
        "{}",
        &shown[shown.len().saturating_sub(300)..]
    );
}

#[test]
fn a_cubic_gate_workspace_is_refused_by_check_and_run_at_the_same_default_limit() {
    // One mode at cutoff 1000: a 16 kB state, but gate tables of about 2/3 * 1000^3
    // amplitudes, twice (21 GB).
    let src = "name big\nversion 1.0\ntarget fock (cutoff_dim=1000)\nDgate(0.1, 0) | 0\noutput n = mean(N(0))\n";
    let m = messages(src, "E0270");
    assert_eq!(m.len(), 1, "{m:?}");
    assert!(
        m[0].contains("gate workspaces") && m[0].contains("1.0 GiB"),
        "{m:?}"
    );
    let file = temp_file("cubic.cv", src);
    let path = file.to_str().expect("utf-8 path");
    for cmd in ["check", "run", "grad"] {
        let (code, err) = cvc(&[cmd, path]);
        assert_eq!(code, 1, "{cmd}: {err}");
        assert!(
            err.contains("E0270") && err.contains("--max-bytes"),
            "{cmd}: {err}"
        );
    }
    // The executor's own guard (past the front end's) says the same in bytes.
    let mut p = check_source(
        "big.cv",
        src,
        &Options {
            max_state_bytes: u64::MAX,
            ..Options::default()
        },
    )
    .program
    .expect("checks with no limit");
    p.cutoff = Some(1000);
    let e = cvc::exec::run::run_program(&p, &cvc::exec::run::RunOptions::default())
        .expect_err("refused by the executor");
    assert!(e.to_string().contains("gate workspaces"), "{e}");
}

#[test]
fn check_simulate_and_run_refuse_at_the_same_byte() {
    // A channel before a gate keeps a density matrix (2 modes at cutoff 10: 160,000 bytes),
    // and the compiled circuit adds its gate matrices: the smallest limit `run` accepts is
    // found by bisection, and `check --simulate` must accept it and refuse one byte less.
    let src = "name dm\nversion 1.0\ntarget fock (cutoff_dim=10)\nLossChannel(0.9) | 0\nBSgate(0.5, 0.1) | [0, 1]\noutput n = mean(N(0))\n";
    let file = temp_file("dm.cv", src);
    let path = file.to_str().expect("utf-8 path");
    let run = |limit: u64| cvc(&["run", path, "--max-bytes", &limit.to_string()]);
    let check = |limit: u64| {
        cvc(&[
            "check",
            "--simulate",
            path,
            "--max-state-bytes",
            &limit.to_string(),
        ])
    };
    let (mut lo, mut hi) = (1u64, 1u64 << 30);
    assert_eq!(run(hi).0, 0, "{}", run(hi).1);
    while lo + 1 < hi {
        let mid = lo + (hi - lo) / 2;
        if run(mid).0 == 0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    assert!(
        hi > 160_000,
        "the density matrix alone is 160,000 bytes: {hi}"
    );
    let (code, err) = run(hi - 1);
    assert_eq!(code, 1, "{err}");
    assert_eq!(check(hi).0, 0, "{}", check(hi).1);
    let (code, err) = check(hi - 1);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("E0270") && err.contains(&format!("limit of {} bytes", hi - 1)),
        "{err}"
    );
}

#[test]
fn a_shot_count_past_the_memory_limit_is_refused_before_drawing() {
    let src = "name s\nversion 1.0\ntarget fock (cutoff_dim=4)\nDgate(0.1, 0) | 0\noutput x = mean(X(0))\n";
    let file = temp_file("shots.cv", src);
    let path = file.to_str().expect("utf-8 path");
    let (code, err) = cvc(&["run", path, "--shots", "100000000000"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("800000000000 bytes") && err.contains("--max-bytes"),
        "{err}"
    );
}

#[test]
fn constant_gate_arguments_outside_their_domain_are_e0233() {
    let head = "name d\nversion 1.0\ntarget fock (cutoff_dim=5)\n";
    let cases = [
        ("LossChannel(2.0) | 0", "`T` must be in [0, 1], got 2"),
        ("LossChannel(-1) | 0", "`T` must be in [0, 1], got -1"),
        ("Thermal(-1) | 0", "`n` must be >= 0, got -1"),
        (
            "Fock(5) | 0",
            "an integer in 0..5 (below the cutoff 5), got 5",
        ),
        ("Fock(-1) | 0", "got -1"),
        ("Fock(2.5) | 0", "got 2.5"),
        (
            "float array U[2, 2] =\n    1, 1\n    0, 1\nInterferometer(U) | [0, 1]",
            "must be unitary",
        ),
        (
            "float array U[2, 2] =\n    0, 1\n    1, 0\nInterferometer(U) | [0, 1, 2]",
            "is 2 x 2, but the operation acts on 3 modes",
        ),
    ];
    for (line, expected) in cases {
        let m = messages(&format!("{head}{line}\n"), "E0233");
        assert_eq!(m.len(), 1, "{line}: {m:?}");
        assert!(m[0].contains(expected), "{line}: {m:?}");
    }
    // Inside the domain: no E0233 (a permutation is unitary; T = 0 and 1 are the ends).
    for line in [
        "LossChannel(1) | 0",
        "LossChannel(0.0) | 0",
        "Thermal(0.5) | 0",
        "Fock(4) | 0",
        "float array U[2, 2] =\n    0, 1\n    1, 0\nInterferometer(U) | [0, 1]",
    ] {
        assert!(
            messages(&format!("{head}{line}\n"), "E0233").is_empty(),
            "{line}"
        );
    }
    // An array where a number belongs is a type error at check time, not debug text at run.
    let m = messages(
        &format!("{head}float array A[2] =\n    1, 2\nRgate(A) | 0\n"),
        "E0224",
    );
    assert_eq!(m, vec!["expected a number, found `array`".to_string()]);
}

#[test]
fn a_non_finite_output_at_run_time_is_an_error_naming_it() {
    let src =
        "name o\nversion 1.0\ntarget fock (cutoff_dim=4)\ninput s\noutput ratio = mean(X(0)) / s\n";
    let file = temp_file("nan_output.cv", src);
    let path = file.to_str().expect("utf-8 path");
    for cmd in ["run", "grad"] {
        let (code, err) = cvc(&[cmd, path, "--input", "s=0"]);
        assert_eq!(code, 1, "{cmd}: {err}");
        assert!(err.contains("output `ratio`[0] is NaN"), "{cmd}: {err}");
    }
    let (code, err) = cvc(&["run", path, "--input", "s=2"]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn gate_arguments_known_at_run_time_are_checked_against_their_domain_in_e0233s_words() {
    let src = "name rt\nversion 1.0\ntarget fock (cutoff_dim=6)\ninput x\nparam t ~ const(0.5)\nSgate(0.3) | 0\nKgate(0.2) | 0\nLossChannel(x) | 0\nKgate(0.2) | 0\nLossChannel(t) | 0\noutput n = mean(N(0))\n";
    let file = temp_file("runtime_domain.cv", src);
    let path = file.to_str().expect("utf-8 path");
    // An input outside [0, 1]: refused at its statement (line 8), in check's words.
    for cmd in ["run", "grad"] {
        let (code, err) = cvc(&[cmd, path, "--input", "x=2"]);
        assert_eq!(code, 1, "{cmd}: {err}");
        assert!(
            err.contains("[E0233]")
                && err.contains("LossChannel: `T` must be in [0, 1], got 2")
                && err.contains("runtime_domain.cv:8:1"),
            "{cmd}: {err}"
        );
    }
    let (code, err) = cvc(&["run", path, "--input", "x=-0.1"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("got -0.1"), "{err}");
    // A param outside it (from a params file): refused at line 10.
    let params = temp_file("runtime_domain.json", "{\"t\": [1.5]}");
    let (code, err) = cvc(&[
        "run",
        path,
        "--input",
        "x=0.5",
        "--params",
        params.to_str().expect("utf-8 path"),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("got 1.5") && err.contains("runtime_domain.cv:10:1"),
        "{err}"
    );
    // Inside the domain, the run-time values give what the same constants give (to rounding:
    // a constant loss runs on its own real kernel, an input-dependent one on the sector kernel).
    let constant = temp_file(
        "runtime_domain_const.cv",
        &src.replace("input x\n", "")
            .replace("LossChannel(x)", "LossChannel(0.25)"),
    );
    let (at_input, _) = run_json_with(path, &["--input", "x=0.25"]);
    let (at_const, _) = run_json_with(constant.to_str().expect("utf-8 path"), &[]);
    assert!(
        (at_input - at_const).abs() <= 1e-13 * at_const.abs(),
        "{at_input} vs {at_const}"
    );
    assert!(at_input > 0.0);
}

/// Output `n`'s value from `cvc run FILE ARGS --format json`.
fn run_json_with(path: &str, args: &[&str]) -> (f64, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
        .arg("run")
        .arg(path)
        .args(args)
        .args(["--format", "json"])
        .output()
        .expect("run cvc");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let v: serde_json::Value = serde_json::from_str(&text).expect("json report");
    (v["outputs"]["n"][0].as_f64().expect("output n"), text)
}

#[test]
fn training_stops_with_the_episode_and_the_gate_when_the_policy_cannot_be_evaluated() {
    let head = "name f\nversion 1.0\ntarget fock (cutoff_dim=6)\ninput s[2]\nparam th[2] ~ normal(0.0, 0.1)\nDgate(th[0]) | 0\nDgate(th[1]) | 1\n";
    let out = |name: &str| {
        let dir = std::env::temp_dir().join(format!("cvc-hostile-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    };
    let train = |file: &std::path::Path, dir: &std::path::Path| {
        cvc(&[
            "train",
            file.to_str().expect("utf-8 path"),
            "--agents",
            "1",
            "--episodes",
            "3",
            "--seed",
            "1",
            "--no-progress",
            "--out",
            dir.to_str().expect("utf-8 path"),
        ])
    };
    // The pole's angular velocity (the second observation value) passes 0.05 within the
    // first episode, taking the transmissivity past 1.
    let by_input = temp_file(
        "fault_input.cv",
        &format!("{head}LossChannel(0.95 + s[1]) | 0\noutput logits = [mean(P(0)), mean(P(1))]\n"),
    );
    let dir = out("input");
    let (code, err) = train(&by_input, &dir);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("agent 0, episode 1: the policy cannot be evaluated: LossChannel: `T` must be in [0, 1], got 1."),
        "{err}"
    );
    // A param initialised outside the domain: refused before the first episode.
    let by_param = temp_file(
        "fault_param.cv",
        &format!("{head}param t ~ const(1.5)\nLossChannel(t) | 0\noutput logits = [mean(P(0)), mean(P(1))]\n"),
    );
    let (code, err) = train(&by_param, &out("param"));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(
            "could not bind the initial parameters: LossChannel: `T` must be in [0, 1], got 1.5"
        ) && !err.contains("the actor sees"),
        "{err}"
    );
}

#[test]
fn check_sizes_the_density_matrix_a_channel_between_gates_needs() {
    // Three modes at cutoff 12: a pure state of 12^3 * 16 = 27,648 bytes, a density matrix of
    // 12^6 * 16 = 47,775,744 bytes. A loss before a Kgate needs the density matrix; the same
    // loss at the end of its mode does not (it acts on the moments).
    let dm = 12u64.pow(6) * 16;
    let gates = "Sgate(0.3) | 0\nSgate(0.3) | 1\nBSgate() | [0, 1]\nSgate(0.3) | 2\n";
    let head = "name dm3\nversion 1.0\ntarget fock (cutoff_dim=12)\n";
    let mixed = temp_file(
        "dm_mixed.cv",
        &format!("{head}LossChannel(0.9) | 0\nKgate(0.1) | 0\n{gates}output n = mean(N(0))\n"),
    );
    let trailing = temp_file(
        "dm_trailing.cv",
        &format!("{head}Kgate(0.1) | 0\n{gates}LossChannel(0.9) | 0\noutput n = mean(N(0))\n"),
    );
    let (mixed, trailing) = (
        mixed.to_str().expect("utf-8 path"),
        trailing.to_str().expect("utf-8 path"),
    );
    let check =
        |path: &str, limit: u64| cvc(&["check", path, "--max-state-bytes", &limit.to_string()]);
    let run = |path: &str, limit: u64| cvc(&["run", path, "--max-bytes", &limit.to_string()]);
    let (code, err) = check(mixed, dm - 1);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("E0270")
            && err.contains("the density matrix would need")
            && err.contains("makes the state a density matrix")
            && err.contains("dm_mixed.cv:3:1"),
        "{err}"
    );
    assert_eq!(check(mixed, dm).0, 0, "{}", check(mixed, dm).1);
    // run refuses the same limit (its state is the density matrix the check sized).
    let (code, err) = run(mixed, dm - 1);
    assert_eq!(code, 1, "{err}");
    // The trailing loss needs no density matrix: check and run accept a limit far below it.
    let small = 1 << 20;
    assert_eq!(check(trailing, small).0, 0, "{}", check(trailing, small).1);
    assert_eq!(run(trailing, small).0, 0, "{}", run(trailing, small).1);
}
