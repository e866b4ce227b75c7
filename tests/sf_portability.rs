//! The `.xbb` portability warnings (W0010, W0012-W0018): each fixture in
//! `tests/fixtures/sf/portability/` says on its first line which codes `cvc check` must give
//! and on which lines; the files Blackbird rejects are checked against the real `blackbird`
//! 0.5 package (the interpreter in `CVC_SF_PYTHON`; skipped with a notice without it).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

const DIR: &str = "tests/fixtures/sf/portability";

/// The codes whose fixture files Blackbird 0.5 rejects with a syntax error.
const BLACKBIRD_REJECTS: &[&str] = &["W0010", "W0012", "W0013", "W0014"];

/// Cases written to a scratch folder rather than committed: `cvc fmt` (whose corpus test reads
/// every fixture) spaces `1.0.0` as `1.0 .0` and `my-prog` as `my - prog`, changing the
/// program, and puts headers in order, removing the warning; its test refuses both.
const SCRATCH_CASES: &[(&str, &str)] = &[
    (
        "W0012_version_1_0_0.xbb",
        "# expect W0012@3\nname a\nversion 1.0.0\ntarget fock (cutoff_dim=5)\n\nDgate(0.1, 0) | 0\n",
    ),
    (
        "W0012_name_dash.xbb",
        "# expect W0012@2\nname my-prog\nversion 1.0\ntarget fock (cutoff_dim=5)\n\nDgate(0.1, 0) | 0\n",
    ),    (
        "W0012_target_before_version.xbb",
        "# expect W0012@4\nname a\ntarget fock (cutoff_dim=5)\nversion 1.0\n\nDgate(0.1, 0) | 0\n",
    ),
    (
        "W0012_type_before_target.xbb",
        "# expect W0020@4 W0012@5\nname a\nversion 1.0\ntype tdm (temporal_modes=2)\ntarget fock (cutoff_dim=5)\n\nDgate(0.1, 0) | 0\n",
    ),
];

fn fixtures() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(DIR)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "xbb"))
        .collect();
    v.sort();
    assert!(v.len() >= 11, "fixtures missing from {DIR}");
    let dir = std::env::temp_dir().join(format!("cvc_sf_portability_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in SCRATCH_CASES {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        v.push(p);
    }
    v
}

/// `(code, line)` pairs from the first line, `# expect W0012@3 W0020@4` (or `# expect nothing`).
fn expected(path: &Path) -> Vec<(String, usize)> {
    let text = std::fs::read_to_string(path).unwrap();
    let first = text.lines().next().unwrap_or("");
    let rest = first
        .strip_prefix("# expect ")
        .expect("first line `# expect ...`");
    rest.split_whitespace()
        .filter_map(|w| w.split_once('@'))
        .map(|(c, l)| (c.to_string(), l.parse().unwrap()))
        .collect()
}

fn found(path: &Path) -> Vec<(String, usize)> {
    let c = cvc::check(path, &cvc::Options::default());
    let src = c.sources.files().next().unwrap().1;
    let mut v: Vec<(String, usize)> = c
        .diagnostics
        .iter()
        .map(|d| {
            let sp = d.primary_span().expect("a span");
            (d.code.to_string(), src.line_col(sp.start as usize).0)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn each_fixture_gets_exactly_its_warnings_on_its_lines() {
    for f in fixtures() {
        let mut want = expected(&f);
        want.sort();
        assert_eq!(found(&f), want, "{}", f.display());
    }
}

#[test]
fn deny_warnings_makes_a_portability_warning_exit_2() {
    let cvc = env!("CARGO_BIN_EXE_cvc");
    let run = |f: &str, deny: bool| {
        let mut c = Command::new(cvc);
        c.arg("check").arg(format!("{DIR}/{f}"));
        if deny {
            c.arg("--deny-warnings");
        }
        c.output().unwrap().status.code()
    };
    assert_eq!(run("W0016_bs_reversed.xbb", false), Some(0));
    assert_eq!(run("W0016_bs_reversed.xbb", true), Some(2));
    assert_eq!(run("portable.xbb", true), Some(0));
}

#[test]
fn the_same_text_as_cv_gets_none_of_them() {
    // the warnings are about Blackbird and SF: a `.cv` reading of the file is not checked
    let text = std::fs::read_to_string(format!("{DIR}/W0013_sin.xbb")).unwrap();
    let c = cvc::check_source("W0013_sin.cv", &text, &cvc::Options::default());
    assert!(c.diagnostics.iter().all(|d| d.code != "W0013"));
}

/// The interpreter with blackbird 0.5, or `None` after printing why the test is skipped.
fn sf_python(test: &str) -> Option<PathBuf> {
    let skip = |why: String| {
        let _ = std::io::stderr().write_all(
            format!("skipped: {test}: {why} (needs quantum-blackbird==0.5.0 and strawberryfields==0.23.0; .ci/run's sf_venv makes one)\n").as_bytes(),
        );
        None
    };
    let py = match std::env::var_os("CVC_SF_PYTHON") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => return skip("CVC_SF_PYTHON not set".into()),
    };
    let ok = Command::new(&py)
        .args(["-c", "import blackbird, strawberryfields as sf; assert blackbird.__version__ == '0.5.0' and sf.__version__ == '0.23.0'"])
        .output();
    match ok {
        Ok(o) if o.status.success() => Some(py),
        _ => skip(format!(
            "{} lacks blackbird 0.5.0 / strawberryfields 0.23.0",
            py.display()
        )),
    }
}

#[test]
fn blackbird_rejects_exactly_the_files_warned_about_it() {
    let Some(py) = sf_python("blackbird_rejects_exactly_the_files_warned_about_it") else {
        return;
    };
    let files = fixtures();
    let out = Command::new(&py)
        .arg("tests/fixtures/sf/blackbird_loads.py")
        .args(&files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut rejected = 0;
    for f in &files {
        let line = text
            .lines()
            .find(|l| l.starts_with(&*f.to_string_lossy()))
            .unwrap_or_else(|| panic!("no verdict for {}", f.display()));
        let says_rejects = expected(f)
            .iter()
            .any(|(c, _)| BLACKBIRD_REJECTS.contains(&c.as_str()));
        let verdict = if says_rejects { "rejected" } else { "accepted" };
        assert!(
            line.ends_with(verdict),
            "{line}: cvc's warnings say {verdict}"
        );
        rejected += says_rejects as usize;
    }
    assert!(rejected >= 10, "every rejection kind has a fixture");
}
