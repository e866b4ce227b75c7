//! `cvc export --to xbb` through the real Strawberry Fields 0.23: every example circuit (inputs
//! bound, and left free for SF's `bind`), the SF defects written around (`reversed_modes.cv`,
//! whose naive Blackbird SF gets wrong), and a trained checkpoint, each run in SF's fock
//! backend and compared with `cvc run --format json` to 1e-10. The interpreter is read from
//! `CVC_SF_PYTHON` (`.ci/run` makes it); without it the tests print a skip notice.

use cvc::ir::export::{to_blackbird, ExportOptions};
use serde_json::Value as J;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const TOL: f64 = 1e-10;

fn sf_python(test: &str) -> Option<PathBuf> {
    let skip = |why: String| {
        let _ = std::io::stderr().write_all(
            format!("skipped: {test}: {why} (needs strawberryfields==0.23.0; .ci/run's sf_venv makes one)\n").as_bytes(),
        );
        None
    };
    let py = match std::env::var_os("CVC_SF_PYTHON") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => return skip("CVC_SF_PYTHON not set".into()),
    };
    let ok = Command::new(&py)
        .args([
            "-c",
            "import strawberryfields as sf; assert sf.__version__ == '0.23.0'",
        ])
        .output();
    match ok {
        Ok(o) if o.status.success() => Some(py),
        _ => skip(format!("{} lacks strawberryfields 0.23.0", py.display())),
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cvc_sf_export_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cvc(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_cvc"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cvc {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// SF's per-mode statistics of each job `(file, free-parameter args)`, in one interpreter.
fn run_sf(py: &Path, jobs: &[(PathBuf, J)]) -> Vec<J> {
    let list: Vec<J> = jobs
        .iter()
        .map(|(f, a)| serde_json::json!({"file": f, "args": a}))
        .collect();
    let mut child = Command::new(py)
        .arg("tests/fixtures/sf/run_sf.py")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(J::Array(list).to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: J = serde_json::from_slice(&out.stdout).unwrap();
    v.as_array().unwrap().clone()
}

/// The largest difference between SF's and cvc's mode statistics and norm, scaled by
/// max(1, |value|).
fn worst_gap(sf: &J, cvc_run: &J) -> f64 {
    assert!(sf.get("error").is_none(), "SF failed: {sf}");
    let (a, b) = (
        sf["modes"].as_array().unwrap(),
        cvc_run["modes"].as_array().unwrap(),
    );
    assert_eq!(a.len(), b.len(), "mode count");
    let mut worst: f64 = 0.0;
    let mut cmp = |x: &J, y: &J| {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        worst = worst.max((x - y).abs() / y.abs().max(1.0));
    };
    for (m, n) in a.iter().zip(b) {
        for k in ["x", "p", "n", "var_x", "var_p"] {
            cmp(&m[k], &n[k]);
        }
    }
    cmp(&sf["norm"], &cvc_run["norm"]);
    worst
}

/// A few input values for an input of `n` elements (set `k`), inside every circuit's range.
fn input_values(n: usize, k: usize) -> Vec<f64> {
    let base = [0.3, -0.2, 0.15, -0.4, 0.25, 0.1];
    (0..n).map(|i| base[i % 6] * [1.0, -0.7][k]).collect()
}

fn input_flag(name: &str, v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("{name}={}", s.join(","))
}

#[test]
fn example_circuits_run_in_sf_to_cvcs_numbers() {
    let Some(py) = sf_python("example_circuits_run_in_sf_to_cvcs_numbers") else {
        return;
    };
    let dir = scratch("examples");
    let mut jobs = Vec::new();
    let mut refs = Vec::new();
    let mut circuits: Vec<PathBuf> = std::fs::read_dir("circuits")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "cv"))
        .collect();
    circuits.sort();
    assert!(circuits.len() >= 10);
    for c in &circuits {
        let prog = cvc::compile(c, &cvc::Options::default()).unwrap();
        let cs = c.to_str().unwrap();
        for k in 0..2 {
            let flags: Vec<String> = prog
                .inputs
                .iter()
                .map(|i| input_flag(&i.name, &input_values(i.shape.iter().product(), k)))
                .collect();
            let out = dir.join(format!(
                "{}_{k}.xbb",
                c.file_stem().unwrap().to_string_lossy()
            ));
            let mut ex = vec!["export", cs, "--to", "xbb", "-o", out.to_str().unwrap()];
            let mut run = vec!["run", cs, "--format", "json"];
            for f in &flags {
                ex.extend(["--input", f.as_str()]);
                run.extend(["--input", f.as_str()]);
            }
            cvc(&ex);
            refs.push((out.clone(), serde_json::from_str::<J>(&cvc(&run)).unwrap()));
            jobs.push((out, serde_json::json!({})));
            if prog.inputs.is_empty() {
                break;
            }
        }
    }
    // cvnn_layer with its input left free: SF binds {x_0}
    let free = dir.join("cvnn_free.xbb");
    cvc(&[
        "export",
        "circuits/cvnn_layer.cv",
        "--to",
        "xbb",
        "-o",
        free.to_str().unwrap(),
    ]);
    assert!(std::fs::read_to_string(&free).unwrap().contains("{x_0}"));
    jobs.push((free.clone(), serde_json::json!({"x_0": 0.35})));
    let run = cvc(&[
        "run",
        "circuits/cvnn_layer.cv",
        "--input",
        "x=0.35",
        "--format",
        "json",
    ]);
    refs.push((free, serde_json::from_str(&run).unwrap()));
    let sf = run_sf(&py, &jobs);
    for (r, (f, want)) in sf.iter().zip(&refs) {
        let gap = worst_gap(r, want);
        assert!(gap <= TOL, "{}: SF and cvc differ by {gap:e}", f.display());
    }
}

#[test]
fn sf_defects_are_written_around() {
    let Some(py) = sf_python("sf_defects_are_written_around") else {
        return;
    };
    let dir = scratch("defects");
    let src = "tests/fixtures/sf/reversed_modes.cv";
    let bound = dir.join("bound.xbb");
    let free = dir.join("free.xbb");
    cvc(&[
        "export",
        src,
        "--to",
        "xbb",
        "--input",
        "a=0.25",
        "-o",
        bound.to_str().unwrap(),
    ]);
    cvc(&["export", src, "--to", "xbb", "-o", free.to_str().unwrap()]);
    let want: J =
        serde_json::from_str(&cvc(&["run", src, "--input", "a=0.25", "--format", "json"])).unwrap();
    let naive = PathBuf::from("tests/fixtures/sf/reversed_modes_naive.xbb");
    let sf = run_sf(
        &py,
        &[
            (bound, serde_json::json!({})),
            (free, serde_json::json!({"a": 0.25})),
            (naive, serde_json::json!({})),
        ],
    );
    assert!(
        worst_gap(&sf[0], &want) <= TOL,
        "bound: {:e}",
        worst_gap(&sf[0], &want)
    );
    assert!(
        worst_gap(&sf[1], &want) <= TOL,
        "free: {:e}",
        worst_gap(&sf[1], &want)
    );
    // the same gates as written: SF drops the MZgates and mixes up the modes
    assert!(
        worst_gap(&sf[2], &want) > 1e-2,
        "SF no longer gets the naive program wrong"
    );
}

#[test]
fn a_trained_checkpoint_runs_in_sf_to_cvcs_numbers() {
    let Some(py) = sf_python("a_trained_checkpoint_runs_in_sf_to_cvcs_numbers") else {
        return;
    };
    let dir = scratch("trained");
    let run_dir = dir.join("run");
    let c = "circuits/cartpole_v1.cv";
    cvc(&[
        "train",
        c,
        "--env",
        "CartPole-v1",
        "--agents",
        "1",
        "--episodes",
        "4",
        "--seed",
        "3",
        "--jobs",
        "1",
        "--no-progress",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    let ckpt = run_dir.join("agent_000/checkpoint.json");
    let ck = ckpt.to_str().unwrap();
    let s = input_flag("s", &input_values(4, 0));
    let out = dir.join("trained.xbb");
    cvc(&[
        "export",
        c,
        "--to",
        "xbb",
        "--params",
        ck,
        "--input",
        &s,
        "-o",
        out.to_str().unwrap(),
    ]);
    let init = cvc(&["export", c, "--to", "xbb", "--input", &s]);
    assert_ne!(
        std::fs::read_to_string(&out).unwrap(),
        init,
        "the checkpoint's params are bound"
    );
    // cvc's numbers at the checkpoint's actor params, as a `{"NAME": [values]}` file
    let prog = cvc::compile(Path::new(c), &cvc::Options::default()).unwrap();
    let st = cvc::rl::checkpoint::load(&ckpt).unwrap();
    let mut named = serde_json::Map::new();
    for (i, d) in prog.params.iter().enumerate() {
        let from = prog.param_offset(i);
        let n: usize = d.shape.iter().product();
        named.insert(
            d.name.clone(),
            serde_json::json!(st.actor_params[from..from + n]),
        );
    }
    let pj = dir.join("params.json");
    std::fs::write(&pj, J::Object(named).to_string()).unwrap();
    let want: J = serde_json::from_str(&cvc(&[
        "run",
        c,
        "--params",
        pj.to_str().unwrap(),
        "--input",
        &s,
        "--format",
        "json",
    ]))
    .unwrap();
    let sf = run_sf(&py, &[(out, serde_json::json!({}))]);
    let gap = worst_gap(&sf[0], &want);
    assert!(gap <= TOL, "trained: SF and cvc differ by {gap:e}");
}

/// The parameter maps of `ascending_form`, without SF: exporting `reversed_modes.cv` and
/// reading the result back with cvc gives the original state (cvc has no axis bug).
#[test]
fn the_rewritten_gates_are_the_same_gates() {
    let src = Path::new("tests/fixtures/sf/reversed_modes.cv");
    let prog = cvc::compile(src, &cvc::Options::default()).unwrap();
    let text = to_blackbird(
        &prog,
        &ExportOptions {
            inputs: vec![("a".into(), vec![0.25])],
            ..ExportOptions::default()
        },
    )
    .unwrap();
    assert!(
        text.contains("BSgate(0.7, 2.741592653589793) | [0, 1]"),
        "{text}"
    );
    let dir = scratch("roundtrip");
    let back = dir.join("back.xbb");
    std::fs::write(&back, &text).unwrap();
    let want: J = serde_json::from_str(&cvc(&[
        "run",
        src.to_str().unwrap(),
        "--input",
        "a=0.25",
        "--format",
        "json",
    ]))
    .unwrap();
    let got: J =
        serde_json::from_str(&cvc(&["run", back.to_str().unwrap(), "--format", "json"])).unwrap();
    let gap = worst_gap(&got, &want);
    assert!(gap <= TOL, "cvc reads its own export {gap:e} away");
    // and the export is clean of the warnings it avoids
    let c = cvc::check(&back, &cvc::Options::default());
    let codes: Vec<&str> = c.diagnostics.iter().map(|d| d.code).collect();
    assert!(
        codes.iter().all(|c| !["W0015", "W0016"].contains(c)),
        "{codes:?}"
    );
}

/// A checkpoint trained at another cutoff than its file's and with `--operators exact`,
/// without SF: the export's `target` line carries the trained cutoff (cvc reading the export
/// back gives the trained circuit's numbers at the checkpoint's params), and the file and
/// stderr warn that SF would run its decompositions of the exact gates. A `{"NAME": [..]}`
/// params file keeps the source's cutoff and no warning.
#[test]
fn an_exact_checkpoint_at_another_cutoff_says_so() {
    let dir = scratch("exact_ckpt");
    let src = dir.join("cx_policy.cv");
    std::fs::write(
        &src,
        "name cx_policy\nversion 1.0\ntarget fock (cutoff_dim=8)\n\ninput s[4]\n\
         param th[3] ~ normal(0.0, 0.1)\n\n\
         Dgate(0.3 * s[0] + 0.2 * s[2], 0) | 0\nDgate(0.3 * s[1] + 0.2 * s[3], pi/2) | 1\n\
         CXgate(th[0]) | [0, 1]\nPgate(th[1]) | 1\nBSgate(th[2], 0) | [0, 1]\n\n\
         output logits = [mean(P(0)), mean(P(1))]\n",
    )
    .unwrap();
    let run_dir = dir.join("run");
    let s = src.to_str().unwrap();
    cvc(&[
        "train",
        s,
        "--env",
        "CartPole-v1",
        "--agents",
        "1",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--jobs",
        "1",
        "--cutoff",
        "6",
        "--operators",
        "exact",
        "--no-progress",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    let ckpt = run_dir.join("agent_000/checkpoint.json");
    let out = dir.join("trained.xbb");
    let input = "s=0.3,-0.2,0.15,-0.4";
    let res = Command::new(env!("CARGO_BIN_EXE_cvc"))
        .args(["export", s, "--to", "xbb", "--params"])
        .arg(&ckpt)
        .args(["--input", input, "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        stderr.contains("warning:") && stderr.contains("--operators exact"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("target fock (cutoff_dim=6)"), "{text}");
    assert!(
        text.contains("# cutoff_dim=6, the cutoff the params were trained at (the source says 8)"),
        "{text}"
    );
    let warning = text
        .lines()
        .find(|l| l.starts_with("# WARNING:"))
        .unwrap_or_else(|| panic!("no warning in {text}"));
    assert!(
        warning.contains("CXgate") && warning.contains("Pgate") && !warning.contains("BSgate"),
        "{warning}"
    );
    // The trained circuit's numbers: the source at the run's cutoff and operators and the
    // checkpoint's params; the export read back (its own cutoff) with exact operators.
    let prog = cvc::compile(&src, &cvc::Options::default()).unwrap();
    let st = cvc::rl::checkpoint::load(&ckpt).unwrap();
    assert_eq!(st.actor_params.len(), prog.param_count());
    let pj = dir.join("params.json");
    std::fs::write(
        &pj,
        serde_json::json!({ "th": st.actor_params }).to_string(),
    )
    .unwrap();
    let run = |args: &[&str]| -> J { serde_json::from_str(&cvc(args)).unwrap() };
    let want = run(&[
        "run",
        s,
        "--cutoff",
        "6",
        "--operators",
        "exact",
        "--params",
        pj.to_str().unwrap(),
        "--input",
        input,
        "--format",
        "json",
    ]);
    let back = run(&[
        "run",
        out.to_str().unwrap(),
        "--operators",
        "exact",
        "--format",
        "json",
    ]);
    let gap = worst_gap(&back, &want);
    assert!(
        gap <= TOL,
        "the export read back is {gap:e} from the trained circuit"
    );
    // At the file's cutoff (8) the numbers differ: the cutoff line matters.
    let at8 = run(&[
        "run",
        s,
        "--operators",
        "exact",
        "--params",
        pj.to_str().unwrap(),
        "--input",
        input,
        "--format",
        "json",
    ]);
    assert!(worst_gap(&at8, &want) > 1e-8);
    // A plain params file: the source's cutoff, no warning.
    let plain = cvc(&[
        "export",
        s,
        "--to",
        "xbb",
        "--params",
        pj.to_str().unwrap(),
        "--input",
        input,
    ]);
    assert!(plain.contains("target fock (cutoff_dim=8)"), "{plain}");
    assert!(!plain.contains("WARNING"), "{plain}");
}
