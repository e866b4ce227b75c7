//! Criterion benchmarks of the front end's scaling: `check` (parse, lower, lint) and the
//! rendering of its diagnostics, on generated files of 1k, 10k and 100k lines of float
//! declarations, lets over an input, chains of lets each using the one before twice, and
//! erroneous lines (unknown names). The cost should grow linearly with the number of lines.
//!
//! `cargo bench --bench frontend -- <filter>`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use cvc::diag::render;
use cvc::{check_source, Options};
use std::hint::black_box;
use std::time::Duration;

const SIZES: [usize; 3] = [1_000, 10_000, 100_000];

/// `n` declarations of floats, each read by the next (so none is unused).
fn declarations(n: usize) -> String {
    let mut s = String::from("name d\nversion 1.0\nfloat a0 = 0.5\n");
    for i in 1..n {
        s.push_str(&format!("float a{i} = a{} + 0.5\n", i - 1));
    }
    s.push_str(&format!("Rgate(a{}) | 0\n", n - 1));
    s
}

/// `n` lets, each a small expression of the input and the previous let.
fn lets(n: usize) -> String {
    let mut s = String::from("name d\nversion 1.0\ninput x\nlet l0 = x * 0.5\n");
    for i in 1..n {
        s.push_str(&format!("let l{i} = x * {i}.5\n"));
    }
    s.push_str(&format!("Rgate(l{}) | 0\n", n - 1));
    s
}

/// `n` lets, each using the one before twice: `2^n` terms were the lets inlined, `n` shared
/// nodes as lowering keeps them.
fn let_chain(n: usize) -> String {
    let mut s = String::from("name d\nversion 1.0\ninput x\nlet c0 = x\n");
    for i in 1..n {
        let p = i - 1;
        s.push_str(&format!("let c{i} = c{p} * c{p} * 0.5 + 0.25\n"));
    }
    s.push_str(&format!("Rgate(c{}) | 0\n", n - 1));
    s
}

/// `n` lines, each an operation on an unknown name (one E0201 per line).
fn errors(n: usize) -> String {
    let mut s = String::from("name d\nversion 1.0\n");
    for i in 0..n {
        s.push_str(&format!("Rgate(b{i}) | 0\n"));
    }
    s
}

fn scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("check");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    for (kind, make) in [
        ("declarations", declarations as fn(usize) -> String),
        ("lets", lets),
        ("let_chain", let_chain),
        ("errors", errors),
    ] {
        for n in SIZES {
            let text = make(n);
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::new(kind, n), &text, |b, text| {
                b.iter(|| {
                    let checked = check_source("bench.cv", black_box(text), &Options::default());
                    let shown = render::render_all(
                        &checked.diagnostics,
                        &checked.sources,
                        false,
                        render::MAX_RENDERED,
                    );
                    black_box((checked.diagnostics.len(), shown.len()))
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, scaling);
criterion_main!(benches);
