//! Tests of the gate table (`cvc::sema::gates`) against the Blackbird/Strawberry Fields corpus.
//!
//! The reference is `tests/fixtures/gates/manifest_ops.json`, a trimmed copy of the operations
//! in `shared/reference/blackbird/manifest.jsonl` (see the fixture README): every name SF 0.23
//! exports and every argument form the SF serializer and Blackbird produced.

use std::collections::HashSet;

use cvc::sema::gates::{self, DefaultValue, ModeCount, OpKind, ParamKind};
use serde_json::Value;

fn fixture() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/gates/manifest_ops.json"
    );
    let text = std::fs::read_to_string(path).expect("fixture readable");
    serde_json::from_str(&text).expect("fixture is JSON")
}

fn forms(fx: &Value) -> &Vec<Value> {
    fx["forms"].as_array().expect("forms array")
}

/// Whether an argument of the corpus' form (see `make_fixture.py`) fits a parameter kind.
/// Real parameters take numbers and expressions (symbolic `{free}`/`q0` or the serializer's
/// string form such as `-0.25*pi`).
fn fits(kind: ParamKind, form: &str) -> bool {
    match kind {
        ParamKind::Real => matches!(form, "int" | "float" | "str" | "symbolic"),
        ParamKind::Complex => matches!(form, "int" | "float" | "complex" | "str" | "symbolic"),
        ParamKind::Int => matches!(form, "int" | "symbolic"),
        ParamKind::Array => matches!(form, "array" | "list" | "int"),
        ParamKind::Bool => form == "bool",
        ParamKind::Str => form == "str",
    }
}

#[test]
fn every_sf_export_is_in_the_table() {
    let fx = fixture();
    let names = fx["sf_all"].as_array().expect("sf_all");
    assert!(names.len() >= 40, "fixture lists SF's exports");
    for n in names {
        let n = n.as_str().expect("name");
        assert!(
            gates::lookup(n).is_some(),
            "{n} missing from the gate table"
        );
    }
}

#[test]
fn every_corpus_op_is_in_the_table_and_its_arguments_fit() {
    let fx = fixture();
    let forms = forms(&fx);
    assert!(forms.len() > 50);
    for f in forms {
        let name = f["op"].as_str().expect("op");
        let file = f["file"].as_str().unwrap_or("?");
        let spec = gates::lookup(name).unwrap_or_else(|| panic!("{name} ({file}) not in table"));
        let args: Vec<&str> = f["args"]
            .as_array()
            .expect("args")
            .iter()
            .map(|a| a.as_str().expect("arg form"))
            .collect();
        let kwargs = f["kwargs"].as_object().expect("kwargs");
        let sf_loads = f["sf_loads"].as_bool().expect("sf_loads");

        if f["no_parens"].as_bool() == Some(true) {
            assert!(spec.allows_no_parens(), "{name} written bare in {file}");
        }
        // SF's serializer writes what SF's loader accepts, except the `serialized_extra`
        // arguments (Fouriergate's fixed angle), where SF itself then fails to load.
        assert!(
            args.len() <= spec.max_positional(),
            "{name}: {} positional > {} ({file})",
            args.len(),
            spec.max_positional()
        );
        if sf_loads {
            assert!(
                spec.accepts_positional(args.len()),
                "{name}: SF loaded {} positional args, table takes {} ({file})",
                args.len(),
                spec.params.len()
            );
        } else if args.len() > spec.params.len() {
            assert!(spec.serialized_extra > 0, "{name} ({file})");
        }
        // Positional args fill params in order; keyword args name the rest; together they
        // cover every required parameter.
        let mut given: HashSet<&str> = HashSet::new();
        for (i, form) in args.iter().enumerate() {
            if let Some(ps) = spec.params.get(i) {
                assert!(
                    fits(ps.kind, form),
                    "{name} arg {i} ({}) is {form}, table says {:?} ({file})",
                    ps.name,
                    ps.kind
                );
                given.insert(ps.name);
            }
        }
        for (k, form) in kwargs {
            let ps = spec
                .param(k)
                .unwrap_or_else(|| panic!("{name} has no parameter {k} ({file})"));
            assert!(given.insert(ps.name), "{name}: {k} given twice ({file})");
            assert!(fits(ps.kind, form.as_str().expect("kw form")), "{name} {k}");
        }
        for ps in spec.params.iter().filter(|p| p.default.is_none()) {
            assert!(
                given.contains(ps.name),
                "{name}: required {} not given ({file})",
                ps.name
            );
        }
        // A program SF compiled for a backend target uses only ops that backend runs.
        if let Some(t) = f["target"].as_str() {
            if ["fock", "gaussian", "bosonic", "tf"].contains(&t) {
                assert!(spec.runs_on(t), "{name} on target {t} ({file})");
            }
        }
        // Mode counts.
        let modes = f["modes"].as_u64().expect("modes") as usize;
        match spec.modes {
            ModeCount::Exactly(m) => assert_eq!(modes, m, "{name} modes ({file})"),
            ModeCount::AtLeast(m) => assert!(modes >= m, "{name} modes ({file})"),
        }
    }
}

#[test]
fn backend_columns_match_what_sf_runs() {
    // Measured by running each op on each SF backend (fixture README).
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/gates/sf_backend_support.json"
    );
    let text = std::fs::read_to_string(path).expect("fixture readable");
    let fx: Value = serde_json::from_str(&text).expect("JSON");
    let ops = fx["ops"].as_object().expect("ops");
    assert!(ops.len() >= 44);
    for (name, row) in ops {
        let spec = gates::lookup(name).unwrap_or_else(|| panic!("{name} not in table"));
        for b in ["fock", "gaussian", "bosonic", "tf"] {
            let measured = row[b].as_bool().expect("bool");
            assert_eq!(
                spec.runs_on(b),
                measured,
                "{name} on {b}: SF says {measured} ({})",
                fx["errors"][name][b]
            );
        }
    }
    // Every table row was probed.
    for g in gates::all() {
        assert!(ops.contains_key(g.name), "{} not probed", g.name);
    }
}

#[test]
fn corpus_covers_known_signatures() {
    // Spot checks of SF 0.23 signatures (ops.py), independent of the corpus forms.
    let bs = gates::lookup("BSgate").expect("BSgate");
    assert_eq!(bs.params[0].name, "theta");
    assert_eq!(
        bs.params[0].default,
        Some(DefaultValue::Real(std::f64::consts::FRAC_PI_4))
    );
    assert_eq!(bs.required_params(), 0);
    let sq = gates::lookup("Squeezed").expect("Squeezed");
    let names: Vec<_> = sq.params.iter().map(|p| p.name).collect();
    assert_eq!(names, ["r", "p"]);
    let cat = gates::lookup("Catstate").expect("Catstate");
    let names: Vec<_> = cat.params.iter().map(|p| p.name).collect();
    assert_eq!(
        names,
        ["a", "phi", "p", "representation", "ampl_cutoff", "D"]
    );
    let mz = gates::lookup("MZgate").expect("MZgate");
    assert_eq!(mz.required_params(), 2);
    assert_eq!(mz.modes, ModeCount::Exactly(2));
    let hom = gates::lookup("MeasureHomodyne").expect("MeasureHomodyne");
    assert!(!hom.allows_no_parens());
    assert_eq!(hom.kind, OpKind::Measurement);
    // Backend facts: Kerr is non-Gaussian; ThermalLossChannel is not in SF's Fock backends.
    let k = gates::lookup("Kgate").expect("Kgate");
    assert!(k.backends.fock && k.backends.tf && !k.backends.gaussian && !k.backends.bosonic);
    let tl = gates::lookup("ThermalLossChannel").expect("TLC");
    assert!(!tl.runs_on("fock") && tl.runs_on("gaussian") && tl.simulated);
}

#[test]
fn aliases_and_shorthands_resolve() {
    assert_eq!(gates::lookup("Vac").map(|g| g.name), Some("Vacuum"));
    assert_eq!(
        gates::lookup("Fourier").map(|g| g.name),
        Some("Fouriergate")
    );
    assert_eq!(
        gates::lookup("MeasureHD").map(|g| g.name),
        Some("MeasureHeterodyne")
    );
    for (short, phi) in [("MeasureX", 0.0), ("MeasureP", std::f64::consts::FRAC_PI_2)] {
        let spec = gates::lookup(short).expect("shorthand row");
        assert!(spec.allows_no_parens());
        let (target, fixed) = gates::canonical(spec);
        assert_eq!(target.name, "MeasureHomodyne");
        assert_eq!(fixed, &[("phi", phi)]);
    }
    let d = gates::lookup("Dgate").expect("Dgate");
    assert_eq!(gates::canonical(d).0.name, "Dgate");
    assert!(gates::lookup("dgate").is_none(), "lookup is case-sensitive");
    assert!(gates::lookup("Kerr").is_none());
}

#[test]
fn names_are_unique_and_shorthands_point_at_rows() {
    let mut seen = HashSet::new();
    for n in gates::all_names() {
        assert!(seen.insert(n), "duplicate name {n}");
    }
    for g in gates::all() {
        for (i, a) in g.params.iter().enumerate() {
            assert!(
                g.params[i + 1..].iter().all(|b| b.name != a.name),
                "{} repeats parameter {}",
                g.name,
                a.name
            );
        }
        // SF requires no required parameter after a defaulted one.
        let first_default = g.params.iter().position(|p| p.default.is_some());
        if let Some(i) = first_default {
            assert!(
                g.params[i..].iter().all(|p| p.default.is_some()),
                "{}",
                g.name
            );
        }
        if let Some(sh) = g.shorthand_for {
            let t = gates::lookup(sh.op).expect("shorthand target");
            for (k, _) in sh.fixed {
                assert!(t.param(k).is_some(), "{} fixes unknown {k}", g.name);
            }
        }
        if g.differentiable {
            assert!(g.simulated, "{} differentiable but not simulated", g.name);
        }
    }
}

/// Fock cutoff of the one-op programs: the defaults' largest action on vacuum (CXgate and
/// CZgate with s = 1) keeps all but about 0.1% of the norm below it.
const CUTOFF: usize = 8;

/// A one-op `.xbb` program applying `g` to its first modes, without a `target` line (so that
/// the front end does not hold it to a Strawberry Fields backend's list; the cutoff is given
/// at run time): every parameter
/// without a default gets a value that makes the op act (0.1 for numbers, small identities
/// and vacuum states for arrays), declared as a Blackbird array where the kind is `Array`.
fn one_op_program(g: &gates::GateSpec) -> String {
    let modes = match g.modes {
        ModeCount::Exactly(n) | ModeCount::AtLeast(n) => n,
    };
    let array =
        |name: &str, kind: &str, rows: usize, cols: usize, at: &dyn Fn(usize, usize) -> f64| {
            let body: Vec<String> = (0..rows)
                .map(|r| {
                    let row: Vec<String> = (0..cols).map(|c| format!("{:?}", at(r, c))).collect();
                    format!("    {}", row.join(", "))
                })
                .collect();
            format!(
                "{kind} array {name}[{rows}, {cols}] =\n{}\n",
                body.join("\n")
            )
        };
    let identity = |r: usize, c: usize| if r == c { 1.0 } else { 0.0 };
    let vacuum = |r: usize, c: usize| if r == 0 && c == 0 { 1.0 } else { 0.0 };
    let (mut decls, mut args) = (String::new(), Vec::new());
    for p in g.params.iter().filter(|p| p.default.is_none()) {
        match p.kind {
            ParamKind::Real | ParamKind::Complex => args.push("0.1".to_string()),
            ParamKind::Int => args.push("1".to_string()),
            ParamKind::Bool => args.push("False".to_string()),
            ParamKind::Str => panic!("{}: no sample value for string `{}`", g.name, p.name),
            ParamKind::Array => {
                let decl = match (g.name, p.name) {
                    // A unitary, a transmissivity matrix or a graph's adjacency: modes x modes.
                    (_, "U" | "T" | "A") => array(p.name, "float", modes, modes, &identity),
                    // A symplectic matrix or a covariance (hbar = 2: vacuum is the identity).
                    (_, "S" | "V") => array(p.name, "float", 2 * modes, 2 * modes, &identity),
                    (_, "d") => array(p.name, "float", 1, 2 * modes, &|_, _| 0.1),
                    ("Ket", "state") => array(p.name, "complex", 1, CUTOFF, &vacuum),
                    ("DensityMatrix", "state") => array(p.name, "complex", CUTOFF, CUTOFF, &vacuum),
                    _ => panic!("{}: no sample value for array `{}`", g.name, p.name),
                };
                decls.push_str(&decl);
                args.push(p.name.to_string());
            }
        }
    }
    let wires: Vec<String> = (0..modes).map(|m| m.to_string()).collect();
    format!(
        "name one_op\nversion 1.0\n\n{decls}\n{}({}) | [{}]\n",
        g.name,
        args.join(", "),
        wires.join(", ")
    )
}

/// The `simulated` flag says what the executor does: every op marked simulated runs (through
/// the `cvc run` path) and keeps the state's norm up to truncation, and every other op the
/// front end accepts is refused by the executor as unsupported. No exceptions: a row and the
/// executor that disagree about any operation fail here.
#[test]
fn simulated_flag_matches_what_the_executor_runs() {
    use cvc::exec::run::{run_program, RunError, RunOptions};
    use cvc::exec::ExecError;
    let opts = RunOptions {
        cutoff: Some(CUTOFF),
        ..RunOptions::default()
    };
    let (mut ran, mut refused, mut wrong) = (0, 0, Vec::new());
    for g in gates::all().iter().filter(|g| g.shorthand_for.is_none()) {
        let src = one_op_program(g);
        let checked = cvc::check_source("one_op.xbb", &src, &cvc::Options::default());
        let Some(program) = checked.program else {
            if g.simulated {
                wrong.push(format!(
                    "{}: marked simulated, does not compile:\n{src}",
                    g.name
                ));
            }
            continue;
        };
        match (run_program(&program, &opts), g.simulated) {
            // Below the cutoff, arguments of 0.1 and the defaults lose under 1% of the norm.
            (Ok(r), true) if r.norm > 0.99 && r.norm < 1.0 + 1e-9 => ran += 1,
            (Ok(r), true) => wrong.push(format!("{}: norm {} after one op", g.name, r.norm)),
            (Ok(_), false) => wrong.push(format!("{}: runs, not marked simulated", g.name)),
            (Err(RunError::Exec(ExecError::Unsupported { .. })), false) => refused += 1,
            (Err(e), _) => wrong.push(format!(
                "{} (simulated: {}): {e}\n{src}",
                g.name, g.simulated
            )),
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    let simulated = gates::all().iter().filter(|g| g.simulated).count();
    assert_eq!(ran, simulated, "every op marked simulated ran");
    assert!(refused > 0, "no unsimulated op reached the executor");
}

/// The `simulated` flag says what the reference simulator (the test oracle, `cvc::sim`) runs
/// too: every op marked simulated has its entry there (a primitive gate, a composite's
/// decomposition, a preparation, a channel or a decomposition of a matrix), runs on the
/// density-matrix simulator and keeps the trace up to truncation; every other op is refused.
/// An op added to the table as simulated without its catalogue entry fails here.
#[test]
fn every_simulated_op_has_a_reference_simulator_entry() {
    use cvc::sim::dm::{run_dm, SimOp};
    use cvc::sim::SimError;
    use num_complex::Complex64 as C;
    let (mut ran, mut wrong) = (0, Vec::new());
    for g in gates::all().iter().filter(|g| g.shorthand_for.is_none()) {
        let modes = match g.modes {
            ModeCount::Exactly(n) | ModeCount::AtLeast(n) => n,
        };
        let identity = |n: usize| -> Vec<C> {
            (0..n * n)
                .map(|i| C::new(if i % (n + 1) == 0 { 1.0 } else { 0.0 }, 0.0))
                .collect()
        };
        let (mut params, mut array) = (Vec::new(), None);
        for p in g.params.iter().filter(|p| p.default.is_none()) {
            match (p.kind, p.name) {
                (ParamKind::Real | ParamKind::Complex, _) => params.push(0.1),
                (ParamKind::Int, _) => params.push(1.0),
                (ParamKind::Array, "U" | "T" | "A") => array = Some(identity(modes)),
                (ParamKind::Array, "S" | "V") => array = Some(identity(2 * modes)),
                (ParamKind::Array, "state") if g.name == "Ket" => {
                    array = Some(
                        (0..CUTOFF)
                            .map(|n| C::new((n == 0) as u8 as f64, 0.0))
                            .collect(),
                    )
                }
                (ParamKind::Array, "state") if g.name == "DensityMatrix" => {
                    array = Some(
                        identity(CUTOFF)
                            .iter()
                            .enumerate()
                            .map(|(i, z)| if i == 0 { *z } else { C::new(0.0, 0.0) })
                            .collect(),
                    )
                }
                _ => {}
            }
        }
        let op = SimOp {
            name: g.name.to_string(),
            params,
            array,
            modes: (0..modes).collect(),
        };
        match (run_dm(&[op], modes, CUTOFF), g.simulated) {
            (Ok(rho), true) => {
                let trace = rho.trace();
                if trace > 0.99 && trace < 1.0 + 1e-9 {
                    ran += 1;
                } else {
                    wrong.push(format!("{}: trace {trace} after one op", g.name));
                }
            }
            (Ok(_), false) => wrong.push(format!("{}: runs, not marked simulated", g.name)),
            (Err(SimError::Unsupported(_)), false) => {}
            (Err(e), _) => wrong.push(format!("{} (simulated: {}): {e}", g.name, g.simulated)),
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    let simulated = gates::all().iter().filter(|g| g.simulated).count();
    assert_eq!(
        ran, simulated,
        "every op marked simulated ran on the oracle"
    );
}

/// Every primitive registered in the simulator's catalogue (which the executor and the
/// reference simulator both run) is a row of the gate table acting on as many modes as its
/// storage form, and builds a matrix from the row's defaults and sample values; the one
/// internal entry without a row is Passive2 (an Interferometer's two-mode factor).
#[test]
fn every_registered_primitive_is_a_row_of_the_table() {
    use cvc::sim::gates::catalogue::PRIMITIVES;
    use cvc::sim::{Gate, Simulator};
    let mut sim = Simulator::new(CUTOFF);
    for def in PRIMITIVES {
        let Some(row) = gates::lookup(def.name) else {
            assert_eq!(
                def.name, "Passive2",
                "{} is registered but has no row",
                def.name
            );
            continue;
        };
        assert_eq!(row.name, def.name, "registered under an alias");
        assert_eq!(
            row.modes,
            ModeCount::Exactly(def.form.modes()),
            "{}: modes",
            def.name
        );
        assert!(
            row.simulated,
            "{}: registered but not marked simulated",
            def.name
        );
        if def.preparation {
            assert_eq!(row.kind, OpKind::Preparation, "{}", def.name);
            continue;
        }
        let params: Vec<f64> = row
            .params
            .iter()
            .filter(|p| p.default.is_none())
            .map(|_| 0.1)
            .collect();
        let g = Gate::from_name(def.name, &params).unwrap();
        assert_eq!(g.args().len(), row.params.len(), "{}", def.name);
        let u = sim.matrix(&g);
        assert!(u.iter().all(|z| z.is_finite()) && u.iter().any(|z| z.norm() > 0.0));
    }
}

#[test]
fn suggest_finds_near_misses() {
    assert_eq!(gates::suggest("Sgat"), Some("Sgate"));
    assert_eq!(gates::suggest("Dgat"), Some("Dgate"));
    assert_eq!(gates::suggest("sgate"), Some("Sgate"));
    assert_eq!(gates::suggest("Sagte"), Some("Sgate"));
    assert_eq!(gates::suggest("BSGate"), Some("BSgate"));
    assert_eq!(gates::suggest("Interferomter"), Some("Interferometer"));
    assert_eq!(gates::suggest("MeasureHomodine"), Some("MeasureHomodyne"));
    assert_eq!(gates::suggest("vac"), Some("Vac"));
    assert_eq!(gates::suggest("LossChanel"), Some("LossChannel"));
    assert_eq!(gates::suggest("Coherant"), Some("Coherent"));
    // Too far from anything.
    assert_eq!(gates::suggest("Kerr"), None);
    assert_eq!(gates::suggest("Hadamard"), None);
    assert_eq!(gates::suggest(""), None);
    assert_eq!(gates::suggest("x"), None);
}

#[test]
fn suggest_returns_a_known_name_for_every_one_edit() {
    // Property: one deletion from any name of 5+ characters is suggested back as some
    // table name at distance <= 1 (ties may pick another row, which must also be close).
    for n in gates::all_names().filter(|n| n.len() >= 5) {
        for i in 0..n.len() {
            let mut typo = n.to_string();
            typo.remove(i);
            let s = gates::suggest(&typo).unwrap_or_else(|| panic!("no suggestion for {typo}"));
            assert!(gates::lookup(s).is_some());
            if s != n {
                // Another name equally close: it must differ from the typo by one edit too.
                assert!(
                    s.len().abs_diff(typo.len()) <= 1,
                    "{typo}: {s} instead of {n}"
                );
            }
        }
    }
}
