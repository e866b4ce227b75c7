//! `cvc fmt`: idempotent on every example and fixture that parses, meaning-preserving (the
//! formatted file lowers to the same program, op for op and number for number), comments
//! kept, and the command line's in-place, `--check`, `--diff` and standard-input modes.

use cvc::ir::Program;
use cvc::source::FileId;
use cvc::syntax::format::{format_source, FormatError};
use cvc::{check, check_source, dialect_of, Options};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.cv` / `.xbb` of `circuits/` and `tests/fixtures/`.
fn corpus() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if matches!(p.extension().and_then(|e| e.to_str()), Some("cv" | "xbb")) {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root().join("circuits"), &mut out);
    walk(&root().join("tests/fixtures"), &mut out);
    out
}

/// The comments of a file, by a scan independent of the formatter: `#` outside a string
/// to the end of the line.
fn comments(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let mut in_str = false;
        for (i, c) in line.char_indices() {
            match c {
                '"' => in_str = !in_str,
                '#' if !in_str => {
                    out.push(line[i..].trim_end().to_string());
                    break;
                }
                _ => {}
            }
        }
    }
    out
}

/// The program with everything that depends on layout (spans, the source text of group
/// labels) left out, for comparing two spellings of one circuit.
fn layout_free(p: &Program) -> String {
    let ops: Vec<String> = p
        .ops
        .iter()
        .map(|o| {
            format!(
                "{} {:?} {:?} {:?} {} {:?}",
                o.name,
                o.args,
                o.kwargs,
                o.modes,
                o.has_parens,
                o.groups.iter().map(|g| g.id).collect::<Vec<_>>()
            )
        })
        .collect();
    let inputs: Vec<String> = p
        .inputs
        .iter()
        .map(|i| format!("{} {:?}", i.name, i.shape))
        .collect();
    let params: Vec<String> = p
        .params
        .iter()
        .map(|i| format!("{} {:?} {:?}", i.name, i.shape, i.init))
        .collect();
    let outputs: Vec<String> = p
        .outputs
        .iter()
        .map(|o| format!("{} {:?} {:?}", o.name, o.shape, o.elements))
        .collect();
    format!(
        "{} {} {:?} {:?} {} {:?}\ninputs {inputs:?}\nparams {params:?}\nfree {:?}\noutputs {outputs:?}\nops\n{}",
        p.name,
        p.version,
        p.target,
        p.program_type,
        p.modes,
        p.cutoff,
        p.free_params,
        ops.join("\n")
    )
}

#[test]
fn formatting_is_idempotent_keeps_comments_and_lowers_to_the_same_program() {
    let files = corpus();
    assert!(files.len() > 100, "corpus too small: {}", files.len());
    let (mut formatted, mut refused, mut compared) = (0, 0, 0);
    for path in &files {
        let text = std::fs::read_to_string(path).expect("read fixture");
        let dialect = dialect_of(path);
        let once = match format_source(FileId(0), &text, dialect) {
            Ok(t) => t,
            Err(FormatError::Syntax(_)) => {
                refused += 1;
                continue;
            }
            Err(e) => panic!("{}: {e}", path.display()),
        };
        formatted += 1;
        let twice = format_source(FileId(0), &once, dialect)
            .unwrap_or_else(|e| panic!("{}: formatted text does not format: {e}", path.display()));
        assert_eq!(once, twice, "{}: not idempotent", path.display());
        assert_eq!(
            comments(&text),
            comments(&once),
            "{}: comments changed",
            path.display()
        );
        // Same program: the formatted text checked as the same file (includes resolve alike).
        let before = check(path, &Options::default());
        if let Some(p0) = &before.program {
            let name = path.display().to_string();
            let after = check_source(&name, &once, &Options::default());
            let p1 = after
                .program
                .as_ref()
                .unwrap_or_else(|| panic!("{}: formatted file has errors", path.display()));
            assert_eq!(layout_free(p0), layout_free(p1), "{}", path.display());
            let codes = |c: &cvc::Checked| c.diagnostics.iter().map(|d| d.code).collect::<Vec<_>>();
            assert_eq!(
                codes(&before),
                codes(&after),
                "{}: diagnostics",
                path.display()
            );
            compared += 1;
        }
    }
    println!(
        "{formatted} formatted, {refused} refused (syntax errors), {compared} compared as programs"
    );
    assert!(compared > 150, "only {compared} programs compared");
    assert!(refused > 0, "the error fixtures include syntax errors");
}

#[test]
fn a_messy_file_gets_the_canonical_layout() {
    let messy = "\
# header comment
version 1.0
name  messy
target fock(cutoff_dim = 6)

input s[2]
param th[2,2]~normal(0.0,0.1)   # trainable
let x=-s[0]**2+2*s[1]


def mix(a,b)|[m,n]
  BSgate(a,b)|[m,n]
for int l in 0:2
  mix(th[l,0],th[l,1]) |[0,1]
  Rgate( x/2 )|0   # rotate
complex array U =
 1, 0j
    0j,1
output y=[mean(X(0)),mean(P(1))]
";
    let canonical = "\
# header comment
name messy
version 1.0
target fock (cutoff_dim=6)

input s[2]
param th[2, 2] ~ normal(0.0, 0.1)  # trainable
let x = -s[0]**2 + 2 * s[1]

def mix(a, b) | [m, n]
    BSgate(a, b) | [m, n]
for int l in 0:2
    mix(th[l, 0], th[l, 1]) | [0, 1]
    Rgate(x/2) | 0  # rotate
complex array U =
    1, 0j
    0j, 1
output y = [mean(X(0)), mean(P(1))]
";
    let got = format_source(FileId(0), messy, cvc::Dialect::Cv).expect("formats");
    assert_eq!(got, canonical);
}

fn cvc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cvc"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cvc-fmt-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

const UGLY: &str = "name t\nversion 1.0\nSgate(0.5,0)|0\n";
const PRETTY: &str = "name t\nversion 1.0\nSgate(0.5, 0) | 0\n";

#[test]
fn check_lists_changed_files_and_writes_nothing() {
    let dir = scratch("check");
    let ugly = dir.join("ugly.cv");
    let pretty = dir.join("pretty.cv");
    std::fs::write(&ugly, UGLY).expect("write");
    std::fs::write(&pretty, PRETTY).expect("write");
    let out = cvc()
        .arg("fmt")
        .arg("--check")
        .arg(&ugly)
        .arg(&pretty)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1));
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(
        listed.contains("ugly.cv") && !listed.contains("pretty.cv"),
        "{listed}"
    );
    assert_eq!(std::fs::read_to_string(&ugly).expect("read"), UGLY);
    let out = cvc()
        .arg("fmt")
        .arg("--check")
        .arg(&pretty)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn diff_prints_a_unified_diff() {
    let dir = scratch("diff");
    let ugly = dir.join("ugly.cv");
    std::fs::write(&ugly, UGLY).expect("write");
    let out = cvc()
        .arg("fmt")
        .arg("--diff")
        .arg(&ugly)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1));
    let diff = String::from_utf8_lossy(&out.stdout);
    assert!(
        diff.contains("--- ") && diff.contains("+++ ") && diff.contains("@@"),
        "{diff}"
    );
    assert!(
        diff.contains("-Sgate(0.5,0)|0\n+Sgate(0.5, 0) | 0\n"),
        "{diff}"
    );
    assert_eq!(std::fs::read_to_string(&ugly).expect("read"), UGLY);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn in_place_rewrite_and_syntax_errors_left_alone() {
    let dir = scratch("inplace");
    let ugly = dir.join("ugly.cv");
    let broken = dir.join("broken.xbb");
    let broken_text = "name b\nversion 1.0\nSgate(0.5,0|0\n";
    std::fs::write(&ugly, UGLY).expect("write");
    std::fs::write(&broken, broken_text).expect("write");
    let out = cvc()
        .arg("fmt")
        .arg(&ugly)
        .arg(&broken)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1), "the broken file fails the run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("E0101") && err.contains("broken.xbb"), "{err}");
    assert_eq!(std::fs::read_to_string(&ugly).expect("read"), PRETTY);
    assert_eq!(std::fs::read_to_string(&broken).expect("read"), broken_text);
    // no temporary file is left beside them
    let names: Vec<String> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stdin_goes_to_stdout() {
    let mut child = cvc()
        .args(["fmt", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(UGLY.as_bytes())
        .expect("write");
    let out = child.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(String::from_utf8_lossy(&out.stdout), PRETTY);
}
