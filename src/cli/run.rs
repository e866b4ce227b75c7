//! `cvc run` / `cvc grad`: the flags, `NAME=VALUES` assignments, and the run report printed as
//! JSON or as human-readable tables.

use super::{compile_with_sources_or_exit, CircuitArgs, Format};
use cvc::diag::{render, Diagnostic};
use cvc::exec::run::{run_program, RunError, RunOptions, RunReport};
use cvc::exec::ExecError;
use serde_json::{json, Map, Value as J};
use std::path::PathBuf;

/// Arguments shared by `cvc run` and `cvc grad`.
#[derive(clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub circuit: CircuitArgs,
    /// `NAME=v1,v2,...` (row-major); inputs not given are 0.
    #[arg(long = "input", value_name = "NAME=VALUES")]
    pub inputs: Vec<String>,
    /// Parameter values: `{"NAME": [flat values]}` or a training checkpoint.
    #[arg(long, value_name = "FILE.json")]
    pub params: Option<PathBuf>,
    /// Seed of the ChaCha8 generator that draws params from their `~ init` (without --params).
    #[arg(long, default_value_t = 0)]
    pub init_seed: u64,
    /// Estimate outputs and mode statistics from N simulated measurement outcomes each
    /// (homodyne for quadratures, photon counting for N); the Jacobian stays exact.
    #[arg(long)]
    pub shots: Option<usize>,
    /// Seed of the generator the shots are drawn from.
    #[arg(long, default_value_t = 0)]
    pub shot_seed: u64,
    /// `NAME=v` for a free `{parameter}` of an .xbb file.
    #[arg(long = "bind", value_name = "NAME=VALUE")]
    pub binds: Vec<String>,
}

/// `cvc run` / `cvc grad`: exit 0 on success, 1 on errors in the file or the flags.
pub fn run_command(a: RunArgs, grad: bool) -> anyhow::Result<()> {
    let (program, sources) = compile_with_sources_or_exit(&a.circuit);
    let fail = |e: &dyn std::fmt::Display| -> ! {
        eprintln!("error: {e}");
        std::process::exit(1);
    };
    let mut opts = RunOptions {
        init_seed: a.init_seed,
        cutoff: a.circuit.cutoff,
        grad,
        max_bytes: Some(a.circuit.max_bytes),
        shots: a.shots,
        shot_seed: a.shot_seed,
        operators: a.circuit.operators.into(),
        ..RunOptions::default()
    };
    for s in &a.inputs {
        let (n, v) = parse_assignment(s).unwrap_or_else(|e| fail(&e));
        // A second value for one input would silently win over the first.
        if opts.inputs.iter().any(|(m, _)| *m == n) {
            fail(&format!("--input {n}: given more than once"));
        }
        opts.inputs.push((n, v));
    }
    for s in &a.binds {
        let (n, v) = parse_assignment(s).unwrap_or_else(|e| fail(&e));
        if opts.binds.iter().any(|(m, _)| *m == n) {
            fail(&format!("--bind {n}: given more than once"));
        }
        match v.as_slice() {
            [x] => opts.binds.push((n, *x)),
            _ => fail(&format!("--bind {s}: expected one value")),
        }
    }
    if let Some(p) = &a.params {
        match std::fs::read_to_string(p) {
            Ok(t) => opts.params_json = Some(t),
            Err(e) => fail(&format!("cannot read `{}`: {e}", p.display())),
        }
    }
    let report = match run_program(&program, &opts) {
        Ok(r) => r,
        // A gate argument that depends on an input or param and took a value outside its
        // domain: drawn at its statement, as `check` draws the same fault of a constant.
        Err(RunError::Exec(ExecError::OutOfDomain { op, why, span })) => {
            let d = Diagnostic::error("E0233", format!("{op}: {why}"))
                .with_primary(span, "outside the parameter's domain at run time")
                .with_note("the argument depends on an input or param, so its value is checked when it is known");
            let color = render::use_color(std::io::IsTerminal::is_terminal(&std::io::stderr()));
            eprint!("{}", render::render(&d, &sources, color));
            std::process::exit(1);
        }
        Err(e) => fail(&e),
    };
    match a.circuit.format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&report_json(&report))?),
        Format::Human => print!("{}", report_text(&report)),
    }
    Ok(())
}

/// Parses `NAME=v1,v2,...`.
pub fn parse_assignment(s: &str) -> Result<(String, Vec<f64>), RunError> {
    let (name, vals) = s
        .split_once('=')
        .ok_or_else(|| RunError::Usage(format!("expected NAME=VALUES, got `{s}`")))?;
    let vals = vals
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| RunError::Usage(format!("`{v}` in `{s}` is not a number")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((name.trim().to_string(), vals))
}

/// `{"outputs": {NAME: [values]}, "modes": [{"x","p","n","var_x","var_p"}], "norm",
/// "shots"?, "jacobian"?: {OUTPUT: {PARAM: [[...]]}}}`.
pub fn report_json(report: &RunReport) -> J {
    let mut outputs = Map::new();
    for (n, v) in &report.outputs {
        outputs.insert(n.clone(), json!(v));
    }
    let modes: Vec<J> = report
        .modes
        .iter()
        .map(|m| json!({"x": m.x, "p": m.p, "n": m.n, "var_x": m.var_x, "var_p": m.var_p}))
        .collect();
    let mut root = Map::new();
    root.insert("outputs".into(), J::Object(outputs));
    root.insert("modes".into(), J::Array(modes));
    root.insert("norm".into(), json!(report.norm));
    if let Some(n) = report.shots {
        root.insert("shots".into(), json!(n));
    }
    if let Some(jac) = &report.jacobian {
        let mut j = Map::new();
        for (o, per) in jac {
            let mut m = Map::new();
            for (p, rows) in per {
                m.insert(p.clone(), json!(rows));
            }
            j.insert(o.clone(), J::Object(m));
        }
        root.insert("jacobian".into(), J::Object(j));
    }
    J::Object(root)
}

/// Human-readable tables: outputs, per-mode statistics, the norm and any Jacobian.
pub fn report_text(report: &RunReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let fmt_vals = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.10}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match report.shots {
        Some(n) => {
            let _ = writeln!(
                s,
                "outputs ({n}-shot estimates; norm and any jacobian exact)"
            );
        }
        None => {
            let _ = writeln!(s, "outputs");
        }
    }
    let w = report
        .outputs
        .iter()
        .map(|(n, _)| n.len())
        .max()
        .unwrap_or(0);
    for (n, v) in &report.outputs {
        let _ = writeln!(s, "  {n:<w$}  [{}]", fmt_vals(v));
    }
    let _ = match report.shots {
        Some(n) => writeln!(
            s,
            "\nmodes (hbar = 2, {n}-shot estimates on the normalised state)"
        ),
        None => writeln!(s, "\nmodes (hbar = 2, unnormalised state)"),
    };
    let _ = writeln!(
        s,
        "  {:>4}  {:>14}  {:>14}  {:>14}  {:>14}  {:>14}",
        "mode", "<x>", "<p>", "<n>", "var(x)", "var(p)"
    );
    for (i, m) in report.modes.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {i:>4}  {:>14.10}  {:>14.10}  {:>14.10}  {:>14.10}  {:>14.10}",
            m.x, m.p, m.n, m.var_x, m.var_p
        );
    }
    let _ = writeln!(s, "\nnorm  {:.12}", report.norm);
    if let Some(jac) = &report.jacobian {
        let _ = writeln!(s, "\njacobian");
        for (o, per) in jac {
            for (p, rows) in per {
                for (i, r) in rows.iter().enumerate() {
                    let _ = writeln!(s, "  d {o}[{i}] / d {p}  [{}]", fmt_vals(r));
                }
            }
        }
    }
    s
}
