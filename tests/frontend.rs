//! Front-end tests: the Blackbird corpus (op lists equal Blackbird's), one fixture per
//! diagnostic code at its line:column (with insta snapshots of the rendered report), lowering
//! semantics (loops, defs, lets, dialects, includes), the CLI, and a bounded fuzz.

use cvc::diag::render;
use cvc::ir::expr::eval_expr;
use cvc::ir::{Arg, Expr, Program, Value};
use cvc::source::FileId;
use cvc::syntax::ast::{BinOp, ExprKind};
use cvc::{check, check_source, Dialect, Options};
use serde_json::Value as J;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

const FIX: &str = "tests/fixtures/frontend";

// ---------------------------------------------------------------- corpus

/// An evaluator of sympy/Python expression strings from the manifest, independent of
/// `ir::lower`: parses with our parser (Python precedence) and evaluates the tree here.
fn eval_text(s: &str, bind: &HashMap<String, f64>) -> f64 {
    let e = cvc::syntax::parse_expr_text(FileId(0), s, 0, Dialect::Cv)
        .unwrap_or_else(|| panic!("manifest expression `{s}` does not parse"));
    eval_ast(&e, bind)
}

fn eval_ast(e: &cvc::syntax::ast::Expr, bind: &HashMap<String, f64>) -> f64 {
    match &e.kind {
        ExprKind::Int(i) => *i as f64,
        ExprKind::Float(f) => *f,
        ExprKind::Name(n) if n == "pi" => std::f64::consts::PI,
        ExprKind::Name(n) | ExprKind::Free(n) => {
            *bind.get(n).unwrap_or_else(|| panic!("unbound `{n}`"))
        }
        ExprKind::Neg(a) => -eval_ast(a, bind),
        ExprKind::Pos(a) => eval_ast(a, bind),
        ExprKind::Binary(op, a, b) => {
            let (x, y) = (eval_ast(a, bind), eval_ast(b, bind));
            match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => x.powf(y),
            }
        }
        ExprKind::Call(f, args) => {
            let x = eval_ast(&args[0], bind);
            match f.name.as_str() {
                "sqrt" => x.sqrt(),
                "exp" => x.exp(),
                "log" => x.ln(),
                "sin" => x.sin(),
                "cos" => x.cos(),
                "tan" => x.tan(),
                other => panic!("function {other} not expected in the manifest"),
            }
        }
        other => panic!("unexpected {other:?} in a manifest expression"),
    }
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

fn eval_ours(e: &Expr, bind: &HashMap<String, f64>) -> f64 {
    eval_expr(e, &mut |leaf| match leaf {
        Expr::Free(n) => bind[n],
        Expr::Measured(m) => bind[&format!("q{m}")],
        other => panic!("unexpected leaf {other:?}"),
    })
}

/// Three bindings of the given names to distinct values.
fn bindings(names: &[String]) -> Vec<HashMap<String, f64>> {
    (0..3)
        .map(|k| {
            names
                .iter()
                .enumerate()
                .map(|(i, n)| (n.clone(), 0.31 + 0.27 * i as f64 + 0.45 * k as f64))
                .collect()
        })
        .collect()
}

fn num(j: &J) -> Option<f64> {
    match j {
        J::Number(n) => n.as_f64(),
        J::String(s) => s.parse().ok(),
        _ => None,
    }
}

fn cmp_value(v: &Value, j: &J, vars: &J, ctx: &str) {
    match (v, j) {
        (Value::Int(a), J::Number(n)) if n.is_i64() => assert_eq!(Some(*a), n.as_i64(), "{ctx}"),
        (Value::Float(a), J::Number(n)) if !n.is_i64() && !n.is_u64() => {
            assert!(
                close(*a, n.as_f64().unwrap_or(f64::NAN)),
                "{ctx}: {a} vs {n}"
            )
        }
        (Value::Bool(a), J::Bool(b)) => assert_eq!(a, b, "{ctx}"),
        (Value::Str(a), J::String(b)) => assert_eq!(a, b, "{ctx}"),
        // a quoted number Blackbird kept as a string: we read it as its value
        (Value::Float(a), J::String(s)) => assert!(
            close(*a, eval_text(s, &HashMap::new())),
            "{ctx}: {a} vs \"{s}\""
        ),
        (Value::Int(a), J::String(s)) => assert!(
            close(*a as f64, eval_text(s, &HashMap::new())),
            "{ctx}: {a} vs \"{s}\""
        ),
        // a TDM program's `p0` array: Blackbird returns its name
        (Value::Array(_), J::String(s)) => {
            let var = vars
                .get(s)
                .unwrap_or_else(|| panic!("{ctx}: no variable {s}"));
            cmp_value(v, var, vars, ctx)
        }
        (Value::Complex(c), J::Object(o)) if o.contains_key("complex") => {
            let re = num(&o["complex"][0]).unwrap_or(f64::NAN);
            let im = num(&o["complex"][1]).unwrap_or(f64::NAN);
            assert!(
                close(c.re, re) && close(c.im, im),
                "{ctx}: {c} vs {re}+{im}j"
            );
        }
        (Value::Array(a), J::Object(o)) if o.contains_key("array") => {
            let arr = &o["array"];
            let shape: Vec<usize> = arr["shape"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|x| x.as_u64())
                .map(|x| x as usize)
                .collect();
            assert_eq!(a.shape, shape, "{ctx}: shape");
            let data = arr["data"].as_array().cloned().unwrap_or_default();
            assert_eq!(a.data.len(), data.len(), "{ctx}: data length");
            for (x, y) in a.data.iter().zip(&data) {
                match y {
                    J::Object(c) => {
                        let re = num(&c["complex"][0]).unwrap_or(f64::NAN);
                        let im = num(&c["complex"][1]).unwrap_or(f64::NAN);
                        assert!(close(x.re, re) && close(x.im, im), "{ctx}: {x} vs {y}");
                    }
                    other => {
                        let r = num(other).unwrap_or(f64::NAN);
                        assert!(close(x.re, r) && x.im == 0.0, "{ctx}: {x} vs {other}");
                    }
                }
            }
        }
        // a list keyword value (`select=[0, 1]`) is a 1-D array
        (Value::Array(a), J::Array(items)) => {
            assert_eq!(a.shape, vec![items.len()], "{ctx}: list length");
            for (x, y) in a.data.iter().zip(items) {
                assert!(
                    close(x.re, num(y).unwrap_or(f64::NAN)) && x.im == 0.0,
                    "{ctx}: {x} vs {y}"
                );
            }
        }
        (v, j) => panic!("{ctx}: ours {v:?}, Blackbird {j}"),
    }
}

fn cmp_arg(a: &Arg, j: &J, vars: &J, ctx: &str) {
    match (a, j) {
        (Arg::Value(v), j) => cmp_value(v, j, vars, ctx),
        (Arg::Expr(e), j) => {
            let (text, names): (String, Vec<String>) = match j {
                J::Object(o) if o.contains_key("symbolic") => (
                    o["symbolic"].as_str().unwrap_or("").to_string(),
                    o["free"]
                        .as_array()
                        .into_iter()
                        .flatten()
                        .filter_map(|x| x.as_str().map(String::from))
                        .collect(),
                ),
                J::Object(o) if o.contains_key("regref_transform") => (
                    o["regref_transform"].as_str().unwrap_or("").to_string(),
                    o["regrefs"]
                        .as_array()
                        .into_iter()
                        .flatten()
                        .filter_map(|x| x.as_u64())
                        .map(|m| format!("q{m}"))
                        .collect(),
                ),
                // a quoted expression of free parameters, kept as a string by Blackbird
                J::String(s) => {
                    let mut names = Vec::new();
                    let mut rest = s.as_str();
                    while let Some(i) = rest.find('{') {
                        let j = rest[i..].find('}').map(|j| i + j).unwrap_or(rest.len());
                        names.push(rest[i + 1..j].to_string());
                        rest = &rest[j.min(rest.len())..];
                        if rest.len() <= 1 {
                            break;
                        }
                        rest = &rest[1..];
                    }
                    (s.clone(), names)
                }
                other => panic!("{ctx}: ours is symbolic, Blackbird {other}"),
            };
            for b in bindings(&names) {
                let want = eval_text(&text, &b);
                let got = eval_ours(e, &b);
                assert!(
                    close(got, want),
                    "{ctx}: {text} at {b:?}: ours {got}, Blackbird {want}"
                );
            }
        }
    }
}

fn cmp_program(p: &Program, rec: &J, file: &str) {
    let ops = rec["operations"].as_array().cloned().unwrap_or_default();
    assert_eq!(p.ops.len(), ops.len(), "{file}: number of ops");
    let vars = rec.get("variables").cloned().unwrap_or(J::Null);
    for (k, (op, j)) in p.ops.iter().zip(&ops).enumerate() {
        let ctx = format!("{file} op {k} ({})", op.name);
        assert_eq!(op.name, j["op"].as_str().unwrap_or(""), "{ctx}: name");
        let modes: Vec<usize> = j["modes"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|m| m.as_u64())
            .map(|m| m as usize)
            .collect();
        assert_eq!(op.modes, modes, "{ctx}: modes");
        assert_eq!(op.has_parens, j.get("args").is_some(), "{ctx}: parentheses");
        if let Some(args) = j.get("args").and_then(|a| a.as_array()) {
            assert_eq!(op.args.len(), args.len(), "{ctx}: number of args");
            for (i, (a, ja)) in op.args.iter().zip(args).enumerate() {
                cmp_arg(a, ja, &vars, &format!("{ctx} arg {i}"));
            }
        }
        let kw = j
            .get("kwargs")
            .and_then(|k| k.as_object())
            .cloned()
            .unwrap_or_default();
        assert_eq!(op.kwargs.len(), kw.len(), "{ctx}: number of kwargs");
        for (name, a) in &op.kwargs {
            let ja = kw
                .get(name)
                .unwrap_or_else(|| panic!("{ctx}: Blackbird has no kwarg {name}"));
            cmp_arg(a, ja, &vars, &format!("{ctx} kwarg {name}"));
        }
    }
    let max = rec["modes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m.as_u64())
        .max();
    assert_eq!(
        p.modes,
        max.map_or(0, |m| m as usize + 1),
        "{file}: modes = max mode + 1"
    );
}

#[test]
fn blackbird_corpus_lowers_to_blackbirds_op_lists() {
    let dir = Path::new(FIX).join("blackbird");
    let manifest = std::fs::read_to_string(dir.join("manifest.jsonl")).expect("manifest");
    let (mut compared, mut others) = (0, 0);
    for line in manifest.lines() {
        let rec: J = serde_json::from_str(line).expect("manifest line");
        let file = rec["file"].as_str().expect("file").to_string();
        let c = check(&dir.join(&file), &Options::default());
        if rec["parses"] == J::Bool(true) {
            let errors: Vec<String> = c
                .diagnostics
                .iter()
                .filter(|d| d.is_error())
                .map(|d| render::render(d, &c.sources, false))
                .collect();
            assert!(
                errors.is_empty(),
                "{file} has errors:\n{}",
                errors.join("\n")
            );
            let p = c.program.as_ref().expect("a program");
            cmp_program(p, &rec, &file);
            compared += 1;
        } else {
            // Blackbird rejects it: we may accept or reject, but reach here without panicking
            others += 1;
        }
    }
    assert_eq!(compared, 161, "programs Blackbird accepts");
    assert_eq!(others, 2);
}

// ---------------------------------------------------------------- one fixture per code

/// The files of fixture folder `sub`, sorted.
fn fixtures_in(sub: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(Path::new(FIX).join(sub))
        .unwrap_or_else(|e| panic!("{sub}: {e}"))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    v
}

fn error_fixtures() -> Vec<PathBuf> {
    fixtures_in("errors")
}

/// `# expect: CODE at LINE:COL` on the first line of each fixture.
fn expectation(path: &Path) -> (String, usize, usize) {
    let text = std::fs::read_to_string(path).expect("fixture");
    let first = text.lines().next().unwrap_or("");
    let rest = first
        .strip_prefix("# expect: ")
        .unwrap_or_else(|| panic!("{}: no expect line", path.display()));
    let (code, at) = rest.split_once(" at ").expect("CODE at L:C");
    let (l, c) = at.split_once(':').expect("L:C");
    (
        code.to_string(),
        l.trim().parse().expect("line"),
        c.trim().parse().expect("col"),
    )
}

#[test]
fn every_fixture_reports_its_code_at_its_place() {
    let fixtures = error_fixtures();
    assert!(fixtures.len() >= 50, "one fixture per code");
    for path in fixtures {
        let (code, line, col) = expectation(&path);
        let c = check(&path, &Options::default());
        let file_name = path
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_string();
        assert!(
            file_name.starts_with(&code),
            "{file_name}: fixture name starts with its code"
        );
        let first = c
            .diagnostics
            .first()
            .unwrap_or_else(|| panic!("{file_name}: no diagnostic"));
        let json: J = serde_json::from_str(&render::render_json(first, &c.sources)).expect("json");
        assert_eq!(json["code"], J::from(code.clone()), "{file_name}: {json}");
        assert_eq!(json["line"], J::from(line), "{file_name}: {json}");
        assert_eq!(json["column"], J::from(col), "{file_name}: {json}");
        assert_eq!(
            c.has_errors(),
            code.starts_with('E'),
            "{file_name}: error iff E code"
        );
        let rendered = render_plain(&c.diagnostics, &c.sources);
        assert!(
            !rendered.contains('\u{1b}'),
            "no colour codes when colour is off"
        );
        assert_fixture_snapshot(&file_name, rendered);
    }
}

/// Diagnostics rendered as `cvc check` prints them, without colour.
fn render_plain(ds: &[cvc::diag::Diagnostic], sources: &cvc::source::SourceMap) -> String {
    ds.iter()
        .map(|d| render::render(d, sources, false))
        .collect()
}

/// `rendered` against `tests/snapshots/<fixture file name, dots as underscores>.snap`.
fn assert_fixture_snapshot(file_name: &str, rendered: String) {
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path("snapshots");
    settings.set_prepend_module_to_snapshot(false);
    settings.bind(|| insta::assert_snapshot!(file_name.replace('.', "_"), rendered));
}

#[test]
fn docs_list_every_code_and_fixtures_cover_them() {
    let docs = std::fs::read_to_string("docs/diagnostics.md").expect("docs/diagnostics.md");
    for path in error_fixtures() {
        let (code, _, _) = expectation(&path);
        assert!(
            docs.contains(&format!("## {code}")),
            "docs/diagnostics.md lacks {code}"
        );
    }
    // and the other way: every code the front end can emit is documented and has a fixture
    // (E0001 is about the file system, E0106 is unreachable with the lexer's number patterns)
    let fixtures: Vec<String> = error_fixtures()
        .iter()
        .chain(&simulate_fixtures())
        .map(|p| expectation(p).0)
        .collect();
    // norm_lint.rs is the one lint outside the front end (it runs the circuit, `--simulate`)
    let mut sources = vec![
        "src/driver.rs".to_string(),
        "src/exec/norm_lint.rs".to_string(),
    ];
    for dir in ["src/syntax", "src/sema", "src/ir", "src/ir/lower"] {
        for e in std::fs::read_dir(dir).expect(dir) {
            let path = e.expect("entry").path();
            if path.is_file() {
                sources.push(path.display().to_string());
            }
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for src in sources {
        let text = std::fs::read_to_string(&src).expect("source");
        for (k, _) in text.match_indices("\"E0").chain(text.match_indices("\"W0")) {
            let code = &text[k + 1..(k + 6).min(text.len())];
            if text[k + 6..].starts_with('"') && code[1..].chars().all(|c| c.is_ascii_digit()) {
                seen.insert(code.to_string());
                assert!(
                    docs.contains(&format!("## {code}")),
                    "{src} emits {code}, docs/diagnostics.md lacks it"
                );
                assert!(
                    fixtures.iter().any(|f| f == code) || code == "E0001" || code == "E0106",
                    "{src} emits {code}, no fixture in tests/fixtures/frontend/errors/"
                );
            }
        }
    }
    assert!(seen.len() >= 59, "found only {seen:?} in the sources");
}

/// Fixtures of the `--simulate` lint (W0011), which `check` alone does not run.
fn simulate_fixtures() -> Vec<PathBuf> {
    fixtures_in("simulate")
}

#[test]
fn simulate_fixtures_report_their_code_at_their_place() {
    let fixtures = simulate_fixtures();
    assert!(!fixtures.is_empty());
    let docs = std::fs::read_to_string("docs/diagnostics.md").expect("docs/diagnostics.md");
    for path in fixtures {
        let (code, line, col) = expectation(&path);
        let file_name = path.file_name().and_then(|s| s.to_str()).unwrap_or("");
        let c = check(&path, &Options::default());
        assert!(
            c.diagnostics.is_empty(),
            "{file_name}: clean without the lint"
        );
        let p = c.program.as_ref().expect("program");
        let ds = cvc::exec::norm_lint::norm_lint(p, 0, c.target_span, 1 << 30);
        let first = ds
            .first()
            .unwrap_or_else(|| panic!("{file_name}: no diagnostic"));
        let json: J = serde_json::from_str(&render::render_json(first, &c.sources)).expect("json");
        assert_eq!(json["code"], J::from(code.clone()), "{file_name}: {json}");
        assert_eq!(json["line"], J::from(line), "{file_name}: {json}");
        assert_eq!(json["column"], J::from(col), "{file_name}: {json}");
        assert!(!first.is_error());
        assert!(docs.contains(&format!("## {code}")), "docs lack {code}");
        assert_fixture_snapshot(file_name, render_plain(&ds, &c.sources));
    }
}

#[test]
fn cli_simulate_warns_about_the_norm_lost_to_the_cutoff() {
    let reupload = "circuits/cartpole_reupload.cv";
    let (rc, out, err) = cvc(&["check", "--simulate", reupload]);
    assert_eq!(rc, 0, "{err}");
    assert!(
        err.contains("[W0011] Warning")
            && err.contains("of its norm to the cutoff 16 over 25 inputs"),
        "{err}"
    );
    assert!(out.contains("ok (1 warning): 2 modes"), "{out}");
    assert_eq!(
        cvc(&["check", "--simulate", "--deny-warnings", reupload]).0,
        2
    );
    // the same diagnostic through the JSON renderer, pointing at the `target` line
    let (rc, out, _) = cvc(&["check", "--simulate", "--format", "json", reupload]);
    assert_eq!(rc, 0);
    let j: J = serde_json::from_str(out.trim()).expect("one JSON object");
    assert_eq!(j["code"], J::from("W0011"));
    assert_eq!(j["severity"], J::from("warning"));
    assert_eq!(j["line"], J::from(27));
    // without --simulate the circuit is not run
    let (rc, out, err) = cvc(&["check", "--deny-warnings", reupload]);
    assert_eq!(rc, 0);
    assert!(
        !err.contains("W0011") && !out.contains("warning"),
        "{out}{err}"
    );
    // a state well inside its cutoff, and a circuit the executor cannot run, get nothing
    let dir = std::env::temp_dir().join(format!("cvc_simulate_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let inside = dir.join("inside.cv");
    std::fs::write(
        &inside,
        "name inside\nversion 1.0\ntarget fock (cutoff_dim=20)\n\nSgate(0.1) | 0\n",
    )
    .expect("write");
    let inside = inside.display().to_string();
    let (rc, out, err) = cvc(&["check", "--simulate", "--deny-warnings", &inside]);
    assert_eq!(rc, 0, "{out}{err}");
    assert!(!err.contains("W0011"), "{err}");
    let tdm = format!("{FIX}/errors/W0020_tdm.xbb");
    let (_, _, err) = cvc(&["check", "--simulate", &tdm]);
    assert!(err.contains("W0020") && !err.contains("W0011"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

// ---------------------------------------------------------------- semantics

fn lower_src(name: &str, src: &str) -> Program {
    let c = check_source(name, src, &Options::default());
    let errs: Vec<String> = c
        .diagnostics
        .iter()
        .filter(|d| d.is_error())
        .map(|d| render::render(d, &c.sources, false))
        .collect();
    assert!(errs.is_empty(), "{}", errs.join("\n"));
    c.program.expect("program")
}

fn codes(name: &str, src: &str) -> Vec<&'static str> {
    check_source(name, src, &Options::default())
        .diagnostics
        .iter()
        .map(|d| d.code)
        .collect()
}

fn f(a: &Arg) -> f64 {
    match a {
        Arg::Value(Value::Float(x)) => *x,
        Arg::Value(Value::Int(i)) => *i as f64,
        other => panic!("not a number: {other:?}"),
    }
}

#[test]
fn nested_loops_unroll_with_groups_and_scoped_variables() {
    let p = lower_src(
        "t.cv",
        "name t\nversion 1.0\nfloat i = 7.0\nfor int a in 0:2\n  for int b in [1, 3]\n    Rgate(0.1*a + b) | a\nRgate(i) | 0\n",
    );
    let got: Vec<(f64, usize)> = p.ops.iter().map(|o| (f(&o.args[0]), o.modes[0])).collect();
    assert_eq!(got, vec![(1.0, 0), (3.0, 0), (1.1, 1), (3.1, 1), (7.0, 0)]);
    assert_eq!(p.ops[0].groups.len(), 2);
    assert_eq!(p.ops[0].groups[0].label, "for a = 0");
    assert_eq!(p.ops[2].groups[1].label, "for b = 1");
    assert_ne!(
        p.ops[0].groups[1].id, p.ops[1].groups[1].id,
        "each iteration is its own group"
    );
    assert!(p.ops[4].groups.is_empty());
    assert_eq!(p.modes, 2);
}

#[test]
fn defs_expand_with_params_and_modes() {
    let p = lower_src(
        "d.cv",
        "name d\nversion 1.0\ninput s[2]\ndef layer(t, u) | [m, n]\n    BSgate(t, 0) | [m, n]\n    Rgate(u) | n\nlayer(s[0], 0.5) | [1, 0]\noutput y = mean(X(0))\n",
    );
    assert_eq!(p.ops.len(), 2);
    assert_eq!(p.ops[0].modes, vec![1, 0]);
    assert_eq!(
        p.ops[0].args[0],
        Arg::Expr(Expr::Input { input: 0, index: 0 })
    );
    assert_eq!(p.ops[1].modes, vec![0]);
    assert_eq!(p.ops[1].groups[0].label, "layer(s[0], 0.5) | [1, 0]");
}

#[test]
fn lets_inline_and_constants_fold() {
    let p = lower_src(
        "l.cv",
        "name l\nversion 1.0\ninput s[2]\nparam th[2, 2] ~ normal(0.0, 0.1)\nlet x = 2 * s + 1\nRgate(x[1] * th[1, 0]) | 0\nRgate(sqrt(4) * pi) | 0\noutput o = [mean(X(0)), var(P(0))]\n",
    );
    let Arg::Expr(e) = &p.ops[0].args[0] else {
        panic!("symbolic")
    };
    let v = eval_expr(e, &mut |l| match l {
        Expr::Input { input: 0, index: 1 } => 0.25,
        Expr::Param { param: 0, index: 2 } => 3.0,
        other => panic!("{other:?}"),
    });
    assert!((v - (2.0 * 0.25 + 1.0) * 3.0).abs() < 1e-15);
    assert!((f(&p.ops[1].args[0]) - 2.0 * std::f64::consts::PI).abs() < 1e-15);
    assert_eq!(p.param_count(), 4);
    assert_eq!(p.outputs[0].shape, vec![2]);
}

#[test]
fn abs_of_a_complex_constant_is_its_real_modulus() {
    let p = lower_src(
        "a.cv",
        "name a\nversion 1.0\ncomplex z = 3+4j\nRgate(abs(z)) | 0\nRgate(abs(-2)) | 0\n",
    );
    assert_eq!(p.ops[0].args[0], Arg::Value(Value::Float(5.0)));
    assert_eq!(f(&p.ops[1].args[0]), 2.0);
}

#[test]
fn xbb_and_cv_dialects_differ_in_unary_minus_int_division_and_indexing() {
    let src = "name p\nversion 1.0\nfloat x = 2.0\nRgate(-x**2) | 0\nint n = 5/2\nRgate(n) | 0\n";
    let x = lower_src("p.xbb", src);
    assert_eq!(f(&x.ops[0].args[0]), 4.0, "(-x)**2 in .xbb");
    assert_eq!(f(&x.ops[1].args[0]), 2.0, "int truncation in .xbb");
    let c = check_source("p.cv", src, &Options::default());
    assert!(
        c.diagnostics.iter().any(|d| d.code == "E0205"),
        ".cv refuses int n = 5/2"
    );
    let cv = lower_src(
        "p.cv",
        "name p\nversion 1.0\nfloat x = 2.0\nRgate(-x**2) | 0\n",
    );
    assert_eq!(f(&cv.ops[0].args[0]), -4.0, "-(x**2) in .cv");
    // --dialect overrides the extension
    let opts = Options {
        dialect: Some(Dialect::Xbb),
        ..Options::default()
    };
    let o = check_source(
        "p.cv",
        "name p\nversion 1.0\nfloat x = 2.0\nRgate(-x**2) | 0\n",
        &opts,
    );
    assert_eq!(f(&o.program.expect("program").ops[0].args[0]), 4.0);
    // linear indexing in .xbb, 2-D in .cv
    let arr = "name a\nversion 1.0\nfloat array A =\n    1.0, 2.0\n    3.0, 4.0\nRgate(A[2]) | 0\n";
    assert_eq!(f(&lower_src("a.xbb", arr).ops[0].args[0]), 3.0);
    let arr2 = arr.replace("A[2]", "A[1, 1]");
    assert_eq!(f(&lower_src("a.cv", &arr2).ops[0].args[0]), 4.0);
}

#[test]
fn complex_literals_keep_their_sign_and_relaxations_parse() {
    let p = lower_src(
        "c.xbb",
        "name c\nversion 1.0\nMeasureHeterodyne(select=-0.43e-4+0.912j) | 0\nSgate(.5,0.1,) | 0\n",
    );
    let Arg::Value(Value::Complex(z)) = &p.ops[0].kwargs[0].1 else {
        panic!("complex")
    };
    assert_eq!((z.re, z.im), (-0.43e-4, 0.912));
    assert_eq!(f(&p.ops[1].args[0]), 0.5);
}

#[test]
fn quoted_values_read_as_what_they_mean() {
    let p = lower_src(
        "q.xbb",
        "name q\nversion 1.0\nSgate(\"9.97e-7\", 0) | 0\nDgate(\"{alpha}\", 0.0) | 0\n",
    );
    assert_eq!(f(&p.ops[0].args[0]), 9.97e-7);
    assert_eq!(p.ops[1].args[0], Arg::Expr(Expr::Free("alpha".into())));
    assert_eq!(p.free_params, vec!["alpha".to_string()]);
    // a genuine string parameter stays a string
    let p = lower_src(
        "k.xbb",
        "name k\nversion 1.0\nCatstate(0.1, 0, 0, \"real\") | 0\n",
    );
    assert!(p.ops[0]
        .args
        .iter()
        .any(|a| *a == Arg::Value(Value::Str("real".into()))));
}

#[test]
fn includes_resolve_relative_and_cycles_are_errors() {
    let p = cvc::compile(
        &Path::new(FIX).join("include/sub/main.xbb"),
        &Options::default(),
    )
    .expect("compiles");
    assert_eq!(
        p.ops.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(),
        vec!["Rgate", "Dgate"]
    );
    assert_eq!(
        f(&p.ops[1].args[0]),
        0.25,
        "the included variable is visible"
    );
    let c = check(&Path::new(FIX).join("include/a.xbb"), &Options::default());
    let cyc = c
        .diagnostics
        .iter()
        .find(|d| d.code == "E0304")
        .expect("cycle error");
    let sp = cyc.primary_span().expect("span");
    let file = c.sources.get(sp.file).expect("file");
    assert!(file.name.ends_with("b.xbb"), "the cycle closes in b.xbb");
    assert_eq!(file.line_col(sp.start as usize), (3, 9));
}

#[test]
fn one_run_reports_every_error_and_keeps_the_rest() {
    let src = "name m\nversion 1.0\nSgate(0.5 | 0\nRgate(0.1) | 0\nDgate(,) | 0\nBSgat(0.1, 0) | [0, 1]\nfoo bar\n";
    let cs = codes("m.cv", src);
    assert_eq!(cs.iter().filter(|c| **c == "E0101").count(), 3, "{cs:?}");
    assert!(
        cs.contains(&"E0229"),
        "checks still run after syntax errors: {cs:?}"
    );
    // the suggestion comes from the gate table
    let c = check_source("m.cv", src, &Options::default());
    let d = c
        .diagnostics
        .iter()
        .find(|d| d.code == "E0229")
        .expect("E0229");
    assert_eq!(d.help.as_deref(), Some("did you mean `BSgate`?"));
}

#[test]
fn memory_guard_follows_the_limit() {
    let src = "name g\nversion 1.0\ntarget fock (cutoff_dim=10)\nfor int i in 0:4\n    Sgate(0.1, 0) | i\n";
    // 10^4 * 16 = 160000 bytes
    let small = Options {
        max_state_bytes: 159_999,
        ..Options::default()
    };
    assert!(check_source("g.cv", src, &small)
        .diagnostics
        .iter()
        .any(|d| d.code == "E0270"));
    let enough = Options {
        max_state_bytes: 160_000,
        ..Options::default()
    };
    assert!(check_source("g.cv", src, &enough).program.is_some());
}

#[test]
fn paper_circuits_check_clean() {
    let mut n = 0;
    for e in std::fs::read_dir("circuits").expect("circuits/") {
        let path = e.expect("entry").path();
        if path.extension().and_then(|s| s.to_str()) != Some("cv") {
            continue;
        }
        let c = check(&path, &Options::default());
        let all: Vec<String> = c
            .diagnostics
            .iter()
            .map(|d| render::render(d, &c.sources, false))
            .collect();
        assert!(
            c.diagnostics.is_empty(),
            "{}:\n{}",
            path.display(),
            all.join("\n")
        );
        n += 1;
        if path
            .file_name()
            .and_then(|s| s.to_str())
            .is_some_and(|s| s == "cartpole_reupload.cv" || s == "cartpole_single.cv")
        {
            assert_eq!(
                c.program.expect("program").param_count(),
                42,
                "{}: the paper's 42 parameters",
                path.display()
            );
        }
    }
    assert!(n >= 2);
}

// ---------------------------------------------------------------- CLI

fn cvc(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run cvc");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_exit_codes_json_and_summary() {
    let clean = format!("{FIX}/blackbird/serializer/147_policy_circuit_policy_L1.xbb");
    let (rc, out, _) = cvc(&["check", &clean]);
    assert_eq!(rc, 0);
    assert!(
        out.contains("2 modes, cutoff none, 16 ops after unrolling, 0 trainable parameters"),
        "{out}"
    );
    let warn = format!("{FIX}/errors/W0002_unused.cv");
    assert_eq!(cvc(&["check", &warn]).0, 0);
    assert_eq!(cvc(&["check", "--deny-warnings", &warn]).0, 2);
    let bad = format!("{FIX}/errors/E0101_two_errors.cv");
    let (rc, out, _) = cvc(&["check", "--format", "json", &bad]);
    assert_eq!(rc, 1);
    let lines: Vec<J> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    assert_eq!(lines.len(), 2);
    for key in [
        "code", "severity", "message", "file", "line", "column", "end",
    ] {
        assert!(lines[0].get(key).is_some(), "missing {key}");
    }
    assert_eq!(lines[0]["end"]["line"], J::from(6));
    // errors win over --deny-warnings, across several files
    assert_eq!(cvc(&["check", "--deny-warnings", &clean, &bad]).0, 1);
    let (rc, _, err) = cvc(&["check", &bad]);
    assert_eq!(rc, 1);
    assert!(
        err.contains("E0101_two_errors.cv:6:12") && !err.contains('\u{1b}'),
        "{err}"
    );
}

#[test]
fn colour_only_on_a_terminal_without_no_color() {
    use std::ffi::OsStr;
    assert!(render::color_wanted(true, None));
    assert!(render::color_wanted(true, Some(OsStr::new(""))));
    assert!(!render::color_wanted(true, Some(OsStr::new("1"))));
    assert!(!render::color_wanted(false, None));
    let c = check_source(
        "c.xbb",
        "name c\nversion 1.0\nSgat(1) | 0\n",
        &Options::default(),
    );
    let d = &c.diagnostics[0];
    assert!(render::render(d, &c.sources, true).contains('\u{1b}'));
    assert!(!render::render(d, &c.sources, false).contains('\u{1b}'));
}

#[test]
fn cli_lower_json_shape() {
    let (rc, out, _) = cvc(&["lower", "--format", "json", "circuits/cartpole_reupload.cv"]);
    assert_eq!(rc, 0);
    let j: J = serde_json::from_str(&out).expect("json");
    for key in [
        "name", "modes", "cutoff", "inputs", "params", "outputs", "ops",
    ] {
        assert!(j.get(key).is_some(), "missing {key}");
    }
    assert_eq!(j["cutoff"], J::from(16));
    let ops = j["ops"].as_array().expect("ops");
    assert!(ops.iter().any(|o| o["args"]
        .as_array()
        .is_some_and(|a| a.iter().any(|x| x.get("expr").is_some()))));
    let (rc, out, _) = cvc(&[
        "lower",
        "--format",
        "json",
        &format!("{FIX}/blackbird/serializer/037_random_any_random_any_00.xbb"),
    ]);
    assert_eq!(rc, 0);
    let j: J = serde_json::from_str(&out).expect("json");
    let last = &j["ops"].as_array().expect("ops")[12];
    assert_eq!(
        last["kwargs"]["select"],
        serde_json::json!({"complex": [-0.185, -0.12]})
    );
    let (rc, text, _) = cvc(&["lower", "circuits/cartpole_reupload.cv"]);
    assert_eq!(rc, 0);
    assert!(text.contains("BSgate("), "{text}");
}

// ---------------------------------------------------------------- docs/language.md

/// The fenced blocks of a markdown file: (info string, body, 1-based line of the fence).
fn fenced_blocks(md: &str) -> Vec<(String, String, usize)> {
    let mut out = Vec::new();
    let mut open: Option<(String, String, usize)> = None;
    for (k, line) in md.lines().enumerate() {
        if let Some(rest) = line.strip_prefix("```") {
            match open.take() {
                None => open = Some((rest.trim().to_string(), String::new(), k + 1)),
                Some(b) => out.push(b),
            }
        } else if let Some((_, body, _)) = open.as_mut() {
            body.push_str(line);
            body.push('\n');
        }
    }
    assert!(open.is_none(), "unclosed code block");
    out
}

/// Every ```cv / ```xbb block of docs/language.md checks with no errors and with exactly the
/// warnings its fence names (```cv warn=W0008); every ```console block `$ cvc ...` prints
/// exactly what the document shows (stdout then stderr, colour off).
#[test]
fn docs_examples_check_clean() {
    let md = std::fs::read_to_string("docs/language.md").expect("docs/language.md");
    let (mut programs, mut consoles) = (0, 0);
    for (info, body, line) in fenced_blocks(&md) {
        let mut words = info.split_whitespace();
        let lang = words.next().unwrap_or("");
        let expect_warn: std::collections::BTreeSet<String> = words
            .filter_map(|w| w.strip_prefix("warn=").map(str::to_string))
            .collect();
        match lang {
            "cv" | "xbb" => {
                // named inside the docs fixture folder so that includes resolve there
                let name = format!("{FIX}/docs/language_md_line{line}.{lang}");
                let c = check_source(&name, &body, &Options::default());
                let rendered: Vec<String> = c
                    .diagnostics
                    .iter()
                    .map(|d| render::render(d, &c.sources, false))
                    .collect();
                assert!(
                    !c.has_errors(),
                    "docs/language.md:{line}: example has errors:\n{}",
                    rendered.join("\n")
                );
                let warns: std::collections::BTreeSet<String> =
                    c.diagnostics.iter().map(|d| d.code.to_string()).collect();
                assert_eq!(
                    warns,
                    expect_warn,
                    "docs/language.md:{line}: warnings differ from the fence's:\n{}",
                    rendered.join("\n")
                );
                programs += 1;
            }
            "console" => {
                let mut lines = body.lines();
                let cmd = lines.next().expect("a command line");
                let args: Vec<&str> = cmd
                    .strip_prefix("$ cvc ")
                    .unwrap_or_else(|| panic!("docs/language.md:{line}: not `$ cvc ...`"))
                    .split_whitespace()
                    .collect();
                let expected: String = lines.map(|l| format!("{l}\n")).collect();
                let (_, out, err) = cvc(&args);
                assert_eq!(
                    format!("{out}{err}"),
                    expected,
                    "docs/language.md:{line}: `{cmd}` prints something else"
                );
                consoles += 1;
            }
            _ => {}
        }
    }
    assert!(programs >= 15, "only {programs} example programs");
    assert!(consoles >= 4, "only {consoles} console examples");
}

// ---------------------------------------------------------------- fuzz

/// Hand-made adversarial inputs: deep nesting, long lines, runaway loops, exponential lets.
/// Each must end quickly with a coded error instead of a crash, hang or huge allocation.
#[test]
fn adversarial_inputs_end_quickly_with_a_code() {
    let mut cases: Vec<(String, &str)> = Vec::new();
    cases.push((
        format!("name x\nversion 1.0\nRgate({}1) | 0\n", "-".repeat(20_000)),
        "E0109",
    ));
    cases.push((
        format!(
            "name x\nversion 1.0\nRgate({}1{}) | 0\n",
            "(".repeat(5_000),
            ")".repeat(5_000)
        ),
        "E0109",
    ));
    let mut nest = String::from("name x\nversion 1.0\n");
    for i in 0..40 {
        nest += &format!("{}for int i{i} in 0:2\n", "  ".repeat(i));
    }
    nest += &format!("{}Rgate(0.1) | 0\n", "  ".repeat(40));
    cases.push((nest, "E0302"));
    cases.push((
        "name x\nversion 1.0\nfor int i in 0:9000000000000\n    Rgate(0.1) | 0\n".into(),
        "E0302",
    ));
    // arrays of 100,000 symbolic elements, 500,000 terms a line, past the program's limit
    let mut blow = String::from("name x\nversion 1.0\ninput s[100000]\n");
    for i in 0..6 {
        blow += &format!("let x{i} = s * s + {i}\n");
    }
    blow += "Rgate(x5[0]) | 0\noutput y = mean(X(0))\n";
    cases.push((blow, "E0215"));
    cases.push((
        "name x\nversion 1.0\ndef f(a) | m\n    f(a) | m\nf(1) | 0\n".into(),
        "E0301",
    ));
    for (src, code) in cases {
        let t = std::time::Instant::now();
        let c = check_source("adv.cv", &src, &Options::default());
        assert!(
            c.diagnostics.iter().any(|d| d.code == code),
            "expected {code}, got {:?}",
            c.diagnostics.iter().map(|d| d.code).collect::<Vec<_>>()
        );
        assert!(
            t.elapsed().as_secs_f64() < 2.0,
            "{code} case took {:?}",
            t.elapsed()
        );
    }
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    /// Corpus and fixture texts to mutate.
    fn seeds() -> Vec<String> {
        let mut v = Vec::new();
        for sub in ["blackbird/serializer", "blackbird/installed", "errors"] {
            if let Ok(rd) = std::fs::read_dir(Path::new(FIX).join(sub)) {
                let mut paths: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
                paths.sort();
                for p in paths.into_iter().step_by(3) {
                    if let Ok(t) = std::fs::read_to_string(&p) {
                        if t.len() < 4000 {
                            v.push(t);
                        }
                    }
                }
            }
        }
        for p in ["circuits/cartpole_reupload.cv", "circuits/cvnn_layer.cv"] {
            if let Ok(t) = std::fs::read_to_string(p) {
                v.push(t);
            }
        }
        v
    }

    const PIECES: &[&str] = &[
        "(",
        ")",
        "[",
        "]",
        "{",
        "}",
        ",",
        "|",
        "=",
        ":",
        "~",
        "-",
        "**",
        "*",
        "/",
        "+",
        "\n",
        "    ",
        "\t",
        "for int i in 0:3\n",
        "def f(a) | m\n",
        "0.5+1j",
        "1e309",
        "99999999999999999999",
        "\"",
        "\"{x}\"",
        "q0",
        "pi",
        "Sgate",
        "MeasureFock",
        "input s[2]\n",
        "param t ~ zeros\n",
        "output y = mean(X(0))\n",
        "include \"x.xbb\"\n",
        "let z = ",
        "A[1, 2]",
        "-x**2",
        "# c\n",
        "é",
        "\0",
    ];

    /// Cases per property: proptest's `PROPTEST_CASES` when set, else 256.
    fn cases() -> u32 {
        std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(256)
    }

    fn run(text: &str, name: &str) {
        for dialect in [Dialect::Xbb, Dialect::Cv] {
            let opts = Options {
                dialect: Some(dialect),
                ..Options::default()
            };
            let t = std::time::Instant::now();
            let c = check_source(name, text, &opts);
            // no hang: each check of a small input ends well within 2 s
            assert!(
                t.elapsed().as_secs_f64() < 2.0,
                "check took {:?} on {text:?}",
                t.elapsed()
            );
            // rendering must not panic either
            for d in c.diagnostics.iter().take(5) {
                let _ = render::render(d, &c.sources, false);
                let _ = render::render_json(d, &c.sources);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn arbitrary_text_never_panics(s in "\\PC{0,200}") {
            run(&s, "fuzz.cv");
        }

        #[test]
        fn token_soup_never_panics(parts in proptest::collection::vec(0..PIECES.len(), 0..40)) {
            let s: String = parts.iter().map(|&i| PIECES[i]).collect();
            run(&s, "soup.xbb");
        }

        #[test]
        fn mutated_corpus_never_panics(seed in 0usize..1000, edits in proptest::collection::vec((0usize..10_000, 0..3u8, 0..PIECES.len()), 1..8)) {
            let seeds = seeds();
            let mut text: Vec<char> = seeds[seed % seeds.len()].chars().collect();
            for (pos, kind, piece) in edits {
                let at = if text.is_empty() { 0 } else { pos % text.len() };
                match kind {
                    0 => { if !text.is_empty() { text.remove(at); } }
                    1 => { for (k, ch) in PIECES[piece].chars().enumerate() { text.insert(at + k, ch); } }
                    _ => { let end = (at + 5).min(text.len()); text.drain(at..end); }
                }
            }
            let s: String = text.into_iter().collect();
            run(&s, "mutated.xbb");
        }
    }
}
