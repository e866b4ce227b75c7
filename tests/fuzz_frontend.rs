//! Front-end fuzzing on stable Rust: a proptest grammar generator writes `.cv` files from the
//! language's statement forms (headers, declarations, lets, gates with hostile constants, loops,
//! defs) mixed with junk lines and invisible characters, and checks the front end's promises on
//! each: `check` never panics, every diagnostic has a code and spans inside its file, the
//! reports render, and a program that checks compiles and runs without a panic (errors are
//! fine). The case count is bounded (`PROPTEST_CASES`, default 256; CI's fuzz stage runs more).

use cvc::diag::render;
use cvc::exec::run::{run_program, RunOptions};
use cvc::{check_source, Options};
use proptest::prelude::*;

/// Constants, hostile ones included (overflow, zero division, huge, negative, fractional).
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        (0u32..5).prop_map(|n| n.to_string()),
        (-3.0f64..3.0).prop_map(|x| format!("{x:.3}")),
        Just("1e400".to_string()),
        Just("1/0".to_string()),
        Just("0**-1".to_string()),
        Just("-1".to_string()),
        Just("2.5".to_string()),
        Just("99999999999999999999".to_string()),
        Just("pi".to_string()),
        Just("[[1, 0], [0, 1]]".to_string()),
    ]
}

/// Names that may or may not be declared by the other lines.
fn name() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("a".to_string()),
        Just("x".to_string()),
        Just("n".to_string()),
        Just("i".to_string()),
        Just("p".to_string()),
        Just("s[0]".to_string()),
        Just("s[5]".to_string()),
        Just("th[1, 0]".to_string()),
    ]
}

fn expr() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![number(), name()];
    leaf.prop_recursive(4, 24, 3, |inner| {
        prop_oneof![
            (
                inner.clone(),
                prop::sample::select(vec!["+", "-", "*", "/", "**"]),
                inner.clone()
            )
                .prop_map(|(a, op, b)| format!("({a} {op} {b})")),
            (
                prop::sample::select(vec!["sin", "exp", "log", "sqrt", "abs", "arctan"]),
                inner.clone()
            )
                .prop_map(|(f, a)| format!("{f}({a})")),
            inner.prop_map(|a| format!("-{a}")),
        ]
    })
}

fn mode() -> impl Strategy<Value = String> {
    prop_oneof![
        (0u32..3).prop_map(|m| m.to_string()),
        Just("[0, 1]".to_string()),
        Just("i".to_string()),
        Just("7".to_string()),
    ]
}

fn gate_line() -> impl Strategy<Value = String> {
    let gate = prop::sample::select(vec![
        "Dgate",
        "Sgate",
        "Rgate",
        "BSgate",
        "LossChannel",
        "Thermal",
        "Fock",
        "Kgate",
        "Interferometer",
        "MeasureFock",
        "NoSuchGate",
    ]);
    (gate, prop::collection::vec(expr(), 0..3), mode())
        .prop_map(|(g, args, m)| format!("{g}({}) | {m}", args.join(", ")))
}

fn statement() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => gate_line(),
        2 => expr().prop_map(|e| format!("float a = {e}")),
        2 => expr().prop_map(|e| format!("let x = {e}")),
        1 => expr().prop_map(|e| format!("int n = {e}")),
        1 => Just("param p ~ normal(0.0, 0.1)".to_string()),
        1 => Just("param th[3, 2] ~ uniform(-1, 1)".to_string()),
        1 => Just("input s[2]".to_string()),
        1 => mode().prop_map(|m| format!("output o = mean(X({m}))")),
        1 => Just("output q = []".to_string()),
        1 => (0u32..4, gate_line()).prop_map(|(k, g)| format!("for int i in 0:{k}\n    {g}")),
        1 => gate_line().prop_map(|g| format!("def f(q)\n    {g}")),
        1 => "[a-z0-9 ()=\\[\\],.*/+-]{0,20}",
        1 => prop::sample::select(vec!["\u{feff}", "\u{0}", "\u{200b}x", "\t", "    ", "$;"])
            .prop_map(String::from),
    ]
}

fn file() -> impl Strategy<Value = String> {
    (
        prop::sample::select(vec!["0", "1", "3", "5", "1000", "-2", "2.5"]),
        prop::collection::vec(statement(), 0..12),
        any::<bool>(),
    )
        .prop_map(|(cutoff, body, header)| {
            let mut s = String::new();
            if header {
                s.push_str("name fuzz\nversion 1.0\n");
            }
            s.push_str(&format!("target fock (cutoff_dim={cutoff})\n"));
            for line in body {
                s.push_str(&line);
                s.push('\n');
            }
            s
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn the_front_end_never_panics_and_places_every_diagnostic(src in file()) {
        let c = check_source("fuzz.cv", &src, &Options::default());
        for d in &c.diagnostics {
            prop_assert!(!d.code.is_empty(), "diagnostic without a code: {d:?}");
            for l in &d.labels {
                let f = c.sources.get(l.span.file).expect("a label's file is loaded");
                prop_assert!(
                    l.span.start <= l.span.end && l.span.end as usize <= f.text.len(),
                    "span {:?} outside its {}-byte file in {src:?}: {d:?}",
                    l.span,
                    f.text.len()
                );
            }
        }
        let _ = render::render_all(&c.diagnostics, &c.sources, false, render::MAX_RENDERED);
        if let Some(p) = &c.program {
            // Errors (no cutoff, too large, bad arguments) are fine; a panic is not.
            let _ = run_program(p, &RunOptions { grad: true, ..RunOptions::default() });
        }
    }
}
