//! Tests of the Fock simulator against the Strawberry Fields / The Walrus reference data in
//! tests/fixtures/sim (gate matrices and derivatives, random circuits, the paper circuit).

use cvc::ir::program::{Observable, ObservableKind, Stat};
use cvc::sim::apply::{re_dot, Which};
use cvc::sim::gates::{bsgate, dgate, kgate, mzgate, rgate, s2gate, sgate, vgate};
use cvc::sim::gates::{SectorKind, SectorTable};
use cvc::sim::observe::{self, ObsScratch};
use cvc::sim::{run_ops, Gate, Ket, OpSpec, Simulator};
use num_complex::Complex64 as C;
use serde_json::Value;

fn load(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/sim/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn cplx(v: &Value) -> C {
    C::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn flat(v: &Value) -> Vec<C> {
    // rows of [re, im] or a list of [re, im]
    let a = v.as_array().unwrap();
    if a.is_empty() {
        return vec![];
    }
    if a[0][0].is_array() {
        a.iter()
            .flat_map(|row| row.as_array().unwrap().iter().map(cplx))
            .collect()
    } else {
        a.iter().map(cplx).collect()
    }
}

fn max_diff(a: &[C], b: &[C]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
}

#[test]
fn single_mode_gates_match_thewalrus() {
    let g = load("gates.json");
    let mut count = 0;
    for e in g["single_mode"].as_array().unwrap() {
        let gate = e["gate"].as_str().unwrap();
        let c = e["cutoff"].as_u64().unwrap() as usize;
        let p = &e["params"];
        let diag = matches!(gate, "Rgate" | "Kgate");
        let n = if diag { c } else { c * c };
        let (mut u, mut d0, mut d1) = (
            vec![C::default(); n],
            vec![C::default(); n],
            vec![C::default(); n],
        );
        let names: Vec<&str> = e["param_order"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        match gate {
            "Dgate" => dgate::d_matrix(f(&p["r"]), f(&p["phi"]), c, &mut u, &mut d0, &mut d1),
            "Sgate" => sgate::d_matrix(f(&p["r"]), f(&p["phi"]), c, &mut u, &mut d0, &mut d1),
            "Rgate" => {
                rgate::matrix(f(&p["phi"]), c, &mut u);
                rgate::d_matrix(f(&p["phi"]), c, &mut d0);
            }
            "Kgate" => {
                kgate::matrix(f(&p["kappa"]), c, &mut u);
                kgate::d_matrix(f(&p["kappa"]), c, &mut d0);
            }
            "Vgate" => {
                let b = vgate::VgateBasis::new(c);
                vgate::matrix(f(&p["gamma"]), &b, &mut u);
                vgate::d_matrix(f(&p["gamma"]), &b, &mut d0);
            }
            other => panic!("unexpected gate {other}"),
        }
        // matrix() alone must agree with d_matrix's U.
        let mut u2 = vec![C::default(); n];
        match gate {
            "Dgate" => dgate::matrix(f(&p["r"]), f(&p["phi"]), c, &mut u2),
            "Sgate" => sgate::matrix(f(&p["r"]), f(&p["phi"]), c, &mut u2),
            _ => u2.copy_from_slice(&u),
        }
        assert!(max_diff(&u, &u2) == 0.0);
        let want = flat(if diag { &e["diag"] } else { &e["matrix"] });
        let tol = 1e-12;
        let dm = max_diff(&u, &want);
        assert!(
            dm < tol,
            "{gate} cutoff {c} set {}: matrix off by {dm}",
            e["set"]
        );
        for (k, name) in names.iter().enumerate() {
            let want = flat(&e["grad"][*name]);
            let got = if k == 0 { &d0 } else { &d1 };
            let dd = max_diff(got, &want);
            assert!(
                dd < tol,
                "{gate} cutoff {c} set {}: d/d{name} off by {dd}",
                e["set"]
            );
        }
        count += 1;
    }
    assert!(count >= 50, "only {count} entries checked");
}

#[test]
fn two_mode_gates_match_thewalrus() {
    let g = load("gates.json");
    let mut count = 0;
    for e in g["two_mode"].as_array().unwrap() {
        let gate = e["gate"].as_str().unwrap();
        let c = e["cutoff"].as_u64().unwrap() as usize;
        let p = &e["params"];
        let names: Vec<&str> = e["param_order"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        let kind = if gate == "S2gate" {
            SectorKind::Diff
        } else {
            SectorKind::Sum
        };
        let t = SectorTable::new(kind, c);
        let n = t.total;
        let (mut u, mut d0, mut d1) = (
            vec![C::default(); n],
            vec![C::default(); n],
            vec![C::default(); n],
        );
        let mut u2 = vec![C::default(); n];
        let a = f(&p[names[0]]);
        let b = f(&p[names[1]]);
        match gate {
            "BSgate" => {
                bsgate::d_matrix(a, b, &t, &mut u, &mut d0, &mut d1);
                bsgate::matrix(a, b, &t, &mut u2);
            }
            "S2gate" => {
                s2gate::d_matrix(a, b, &t, &mut u, &mut d0, &mut d1);
                s2gate::matrix(a, b, &t, &mut u2);
            }
            "MZgate" => {
                mzgate::d_matrix(a, b, &t, &mut u, &mut d0, &mut d1);
                mzgate::matrix(a, b, &t, &mut u2);
            }
            other => panic!("unexpected gate {other}"),
        }
        assert!(max_diff(&u, &u2) == 0.0);
        let idx: Vec<[usize; 4]> = e["indices"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| {
                let a = v.as_array().unwrap();
                [0, 1, 2, 3].map(|k| a[k].as_u64().unwrap() as usize)
            })
            .collect();
        let dense = |vals: &[C]| {
            let mut d = vec![C::default(); c * c * c * c];
            for (ix, v) in idx.iter().zip(vals) {
                d[((ix[0] * c + ix[1]) * c + ix[2]) * c + ix[3]] = *v;
            }
            d
        };
        let want = dense(&flat(&e["values"]));
        let dm = max_diff(&t.to_dense(&u), &want);
        assert!(
            dm < 1e-12,
            "{gate} cutoff {c} set {}: matrix off by {dm}",
            e["set"]
        );
        for (k, name) in names.iter().enumerate() {
            let want = dense(&flat(&e["grad"][*name]));
            let got = if k == 0 { &d0 } else { &d1 };
            let dd = max_diff(&t.to_dense(got), &want);
            assert!(
                dd < 1e-12,
                "{gate} cutoff {c} set {}: d/d{name} off by {dd}",
                e["set"]
            );
        }
        count += 1;
    }
    assert!(count >= 15, "only {count} entries checked");
}

fn ops_of(v: &Value, key: &str, subst: &dyn Fn(&str) -> f64) -> Vec<OpSpec> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|o| OpSpec {
            name: o["gate"].as_str().unwrap().to_string(),
            params: o[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|a| match a {
                    Value::String(s) => subst(s),
                    x => f(x),
                })
                .collect(),
            modes: o["modes"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| m.as_u64().unwrap() as usize)
                .collect(),
        })
        .collect()
}

fn check_stats(ket: &Ket, case: &Value, tol: f64, what: &str) {
    let want = flat(&case["ket"]);
    let dk = max_diff(&ket.amps, &want);
    assert!(dk < tol, "{what}: ket off by {dk}");
    let num = |v: &Value| -> Vec<f64> {
        match v {
            Value::String(s) => serde_json::from_str::<Vec<f64>>(s).unwrap(),
            v => v.as_array().unwrap().iter().map(f).collect(),
        }
    };
    for m in 0..ket.modes {
        let s = observe::mode_stats(ket, m);
        for (key, got) in [
            ("X", s.mean_x),
            ("P", s.mean_p),
            ("var_X", s.var_x),
            ("var_P", s.var_p),
            ("mean_photon", s.mean_n),
        ] {
            let w = num(&case[key])[m];
            assert!(
                (got - w).abs() < tol,
                "{what}: {key}[{m}] = {got}, want {w}"
            );
        }
    }
    let tr = match &case["trace"] {
        Value::String(s) => s.parse::<f64>().unwrap(),
        v => f(v),
    };
    assert!((ket.norm_sqr() - tr).abs() < tol, "{what}: trace");
}

#[test]
fn random_circuits_match_sf() {
    let r = load("random_circuits.json");
    let progs = r["programs"].as_array().unwrap();
    for p in progs {
        let id = p["id"].as_str().unwrap();
        let modes = p["num_modes"].as_u64().unwrap() as usize;
        let c = p["cutoff"].as_u64().unwrap() as usize;
        let ops = ops_of(&p["ops"], "params", &|s| panic!("symbolic {s}"));
        let ket = run_ops(&ops, modes, c).unwrap_or_else(|e| panic!("{id}: {e}"));
        check_stats(&ket, p, 1e-10, id);
    }
    assert_eq!(progs.len(), 30);
}

/// The paper circuit's op list with theta and x substituted.
fn paper_ops(p: &Value, variant: &str, case: &Value) -> Vec<OpSpec> {
    let parse = |v: &Value| -> Vec<f64> {
        match v {
            Value::String(s) => serde_json::from_str::<Vec<f64>>(s).unwrap(),
            v => v.as_array().unwrap().iter().map(f).collect(),
        }
    };
    let theta = parse(&case["params"]);
    let x = parse(&case["x"]);
    let subst = move |s: &str| {
        let (name, rest) = s.split_once('[').unwrap();
        let i: usize = rest.trim_end_matches(']').parse().unwrap();
        match name {
            "theta" => theta[i],
            "x" => x[i],
            _ => panic!("{s}"),
        }
    };
    ops_of(&p["programs"][variant]["ops"], "args", &subst)
}

#[test]
fn paper_circuit_matches_sf() {
    let p = load("paper_circuit.json");
    let cases = p["cases"].as_array().unwrap();
    for case in cases {
        let variant = case["variant"].as_str().unwrap();
        let ops = paper_ops(&p, variant, case);
        let ket = run_ops(&ops, 2, 16).unwrap();
        check_stats(
            &ket,
            case,
            1e-10,
            &format!("{variant} {} {}", case["vector"], case["input"]),
        );
    }
    assert!(cases.len() >= 10);
}

/// Reverse pass over the paper circuit with the adjoint primitives: d<X_k>/dtheta and
/// d<P_k>/dtheta against SF's TF-backend gradients (and Richardson FD for the zero vector).
#[test]
#[allow(clippy::needless_range_loop)]
fn paper_circuit_adjoint_gradients_match_sf() {
    let p = load("paper_circuit.json");
    let parse = |v: &Value| -> Vec<Vec<f64>> {
        match v {
            Value::String(s) => serde_json::from_str(s).unwrap(),
            v => serde_json::from_value(v.clone()).unwrap(),
        }
    };
    let mut checked = 0;
    for case in p["cases"].as_array().unwrap() {
        let variant = case["variant"].as_str().unwrap();
        let prog = &p["programs"][variant]["ops"];
        // which op argument is theta[i]
        let slots: Vec<Vec<Option<usize>>> = prog
            .as_array()
            .unwrap()
            .iter()
            .map(|o| {
                o["args"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|a| {
                        a.as_str()
                            .and_then(|s| s.strip_prefix("theta["))
                            .map(|s| s.trim_end_matches(']').parse().unwrap())
                    })
                    .collect()
            })
            .collect();
        let ops = paper_ops(&p, variant, case);
        let gates: Vec<Gate> = ops
            .iter()
            .map(|o| Gate::from_name(&o.name, &o.params).unwrap())
            .collect();
        let mut sim = Simulator::new(16);
        let mut states = vec![Ket::vacuum(2, 16).unwrap()];
        for (g, o) in gates.iter().zip(&ops) {
            let mut k = states.last().unwrap().clone();
            sim.apply(&mut k, g, &o.modes, Which::U).unwrap();
            states.push(k);
        }
        let tol = if case["grad_method"] == "fd" {
            1e-7
        } else {
            1e-9
        };
        for (key, kind) in [("grad_X", 0), ("grad_P", 1)] {
            let want = parse(&case[key]);
            for mode in 0..2 {
                let obs = Observable {
                    stat: Stat::Mean,
                    kind: if kind == 0 {
                        ObservableKind::X(mode)
                    } else {
                        ObservableKind::P(mode)
                    },
                };
                let last = states.last().unwrap();
                let mut g = vec![C::default(); last.amps.len()];
                let mut sc = ObsScratch::default();
                let mut ws = cvc::sim::apply::Workspace::new();
                observe::grad_expectation(last, &obs, &mut g, &mut sc, &mut ws);
                let mut grad = vec![0.0; want[mode].len()];
                let mut cbuf = vec![C::default(); 16 * 16 * 16];
                for (i, (gate, o)) in gates.iter().zip(&ops).enumerate().rev() {
                    let psi_in = &states[i];
                    let st = gate.structure();
                    let n = sim.len_of(st);
                    let cb = &mut cbuf[..n];
                    sim.contract(st, &g, &psi_in.amps, 2, &o.modes, cb).unwrap();
                    let (u, d) = sim.d_matrix(gate);
                    for (j, slot) in slots[i].iter().enumerate() {
                        if let Some(t) = slot {
                            grad[*t] += 2.0 * re_dot(d[j], cb);
                        }
                    }
                    let u = u.to_vec();
                    sim.apply_matrix(&mut g, 2, st, &u, &o.modes, Which::Adjoint)
                        .unwrap();
                }
                for (t, (a, b)) in grad.iter().zip(&want[mode]).enumerate() {
                    assert!(
                        (a - b).abs() < tol,
                        "{variant} {}: {key}[{mode}][{t}] = {a}, want {b}",
                        case["vector"]
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 20);
}

/// Programs from the Blackbird corpus with SF 0.23 Fock-backend reference values (composite
/// gates, Interferometer, GaussianTransform, LossChannel, mixed preparations), run on the
/// density matrix.
#[test]
fn blackbird_programs_match_sf_fock_backend() {
    use cvc::sim::dm::{run_dm, SimOp};
    let b = load("blackbird_fock.json");
    let progs = b["programs"].as_array().unwrap();
    let mut failures = Vec::new();
    let mut gaussian = 0;
    let mut nan_refs = 0;
    for p in progs {
        let file = p["file"].as_str().unwrap();
        let modes = p["modes"].as_u64().unwrap() as usize;
        let c = p["cutoff"].as_u64().unwrap() as usize;
        let ops: Vec<SimOp> = p["ops"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| SimOp {
                name: o["op"].as_str().unwrap().to_string(),
                params: o["params"].as_array().unwrap().iter().map(f).collect(),
                array: o["array"].as_array().map(|a| a.iter().map(cplx).collect()),
                modes: o["modes"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|m| m.as_u64().unwrap() as usize)
                    .collect(),
            })
            .collect();
        if p["ref"]["trace"].is_string() {
            // SF itself returned NaN for this program: nothing to compare against
            nan_refs += 1;
            continue;
        }
        if ops.iter().any(|o| o.name == "GaussianTransform") {
            // Bloch-Messiah as SF decomposes it: must match like everything else.
            gaussian += 1;
        }
        let dm = match run_dm(&ops, modes, c) {
            Ok(d) => d,
            Err(e) => {
                failures.push(format!("{file}: {e}"));
                continue;
            }
        };
        let r = &p["ref"];
        // Three 3-mode programs apply a two-mode gate to modes (2, 0), which SF 0.23's numpy
        // Fock backend mis-applies (see the reference README); they agree only to 1e-5..2e-3.
        let suspect = ["005_random_fock", "027_random_fock", "029_random_fock"]
            .iter()
            .any(|s| file.contains(s));
        let tol = if suspect { 5e-3 } else { 1e-8 };
        let mut bad = Vec::new();
        if (dm.trace() - f(&r["trace"])).abs() > tol {
            bad.push(format!("trace {} vs {}", dm.trace(), f(&r["trace"])));
        }
        for m in 0..modes {
            let s = observe::mode_stats_dm(&dm, m);
            for (key, got) in [
                ("x_mean", s.mean_x),
                ("p_mean", s.mean_p),
                ("x_var", s.var_x),
                ("p_var", s.var_p),
                ("mean_photon", s.mean_n),
            ] {
                let w = f(&r[key][m]);
                if (got - w).abs() > tol {
                    bad.push(format!("{key}[{m}] {got} vs {w}"));
                }
            }
        }
        if !bad.is_empty() {
            let names: Vec<&str> = p["ops"]
                .as_array()
                .unwrap()
                .iter()
                .map(|o| o["op"].as_str().unwrap())
                .collect();
            failures.push(format!("{file} {names:?}: {}", bad.join("; ")));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} programs differ:\n{}",
        failures.len(),
        progs.len(),
        failures.join("\n")
    );
    assert!(progs.len() >= 80);
    assert_eq!(gaussian, 3);
    assert!(nan_refs <= 1);
}
