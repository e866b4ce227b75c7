//! `cvc bench`: the flags, and the measured figures printed as JSON or as a table.

use super::{compile_or_exit, CircuitArgs, Format};
use cvc::exec::bench::{bench_program, BenchOptions, BenchReport};
use serde_json::{json, Map, Value as J};

/// Arguments of `cvc bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub circuit: CircuitArgs,
    /// Inputs per batched forward + gradient.
    #[arg(long, default_value_t = 8)]
    pub batch: usize,
    /// Timed samples per figure.
    #[arg(long, default_value_t = 50)]
    pub samples: usize,
    /// Seed of the params (`~ init`) and of the random inputs.
    #[arg(long, default_value_t = 0)]
    pub init_seed: u64,
}

/// `cvc bench`: exit 0 on success, 1 on errors in the file or the flags.
pub fn bench_command(a: BenchArgs) -> anyhow::Result<()> {
    let program = compile_or_exit(&a.circuit);
    let opts = BenchOptions {
        cutoff: a.circuit.cutoff,
        batch: a.batch,
        samples: a.samples,
        seed: a.init_seed,
        max_bytes: a.circuit.max_bytes,
        operators: a.circuit.operators.into(),
        ..BenchOptions::default()
    };
    match bench_program(&program, &opts) {
        Ok(r) => match a.circuit.format {
            Format::Json => println!("{}", report_json(&r)),
            Format::Human => print!("{}", report_text(&r)),
        },
        Err(e) => {
            eprintln!("error: {}: {e}", a.circuit.file.display());
            std::process::exit(1);
        }
    }
    Ok(())
}

/// `{"forward_us", "grad_us", "batch_grad_us"` (medians), `"<figure>_{min,p10,p90,max}_us"`,
/// `"cutoff", "batch", "samples", "modes", "params", "inputs", "outputs", "mixed"}`.
pub fn report_json(r: &BenchReport) -> J {
    let mut m = Map::new();
    for (name, s) in [
        ("forward", &r.forward),
        ("grad", &r.grad),
        ("batch_grad", &r.batch_grad),
    ] {
        m.insert(format!("{name}_us"), json!(s.median));
        m.insert(format!("{name}_min_us"), json!(s.min));
        m.insert(format!("{name}_p10_us"), json!(s.p10));
        m.insert(format!("{name}_p90_us"), json!(s.p90));
        m.insert(format!("{name}_max_us"), json!(s.max));
    }
    m.insert("cutoff".into(), json!(r.cutoff));
    m.insert("batch".into(), json!(r.batch));
    m.insert("samples".into(), json!(r.samples));
    m.insert("modes".into(), json!(r.modes));
    m.insert("params".into(), json!(r.params));
    m.insert("inputs".into(), json!(r.inputs));
    m.insert("outputs".into(), json!(r.outputs));
    m.insert("mixed".into(), json!(r.mixed));
    J::Object(m)
}

/// A table: one row per figure, microseconds.
pub fn report_text(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} mode(s), cutoff {}, {} params, {} inputs, {} outputs{}; {} samples",
        r.modes,
        r.cutoff,
        r.params,
        r.inputs,
        r.outputs,
        if r.mixed { ", density matrix" } else { "" },
        r.samples
    );
    let _ = writeln!(
        s,
        "{:<28} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "figure (us)", "median", "min", "p10", "p90", "max"
    );
    let batch_name = format!("forward+grad batch {}", r.batch);
    for (name, sp) in [
        ("forward", &r.forward),
        ("forward+grad", &r.grad),
        (batch_name.as_str(), &r.batch_grad),
    ] {
        let _ = writeln!(
            s,
            "{:<28} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1}",
            name, sp.median, sp.min, sp.p10, sp.p90, sp.max
        );
    }
    s
}
