//! Executor tests: the paper circuit against Strawberry Fields (values, kets, gradients) and
//! reverse-mode gradients against central finite differences on random programs.

use cvc::exec::build::paper_program;
use cvc::exec::{Circuit, CompileOptions};
use serde_json::Value as J;

fn fixture() -> J {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/exec/paper_circuit.json"
    ))
    .expect("fixture");
    serde_json::from_str(&text).expect("json")
}

fn f64s(v: &J) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn paper_circuit_matches_strawberry_fields() {
    let fx = fixture();
    let n_params = fx["param_names"].as_array().unwrap().len();
    let cutoff = fx["cutoff"].as_u64().unwrap() as usize;
    let mut checked = 0;
    for variant in ["single", "reupload"] {
        let prog = paper_program(&fx["programs"][variant]["ops"], n_params, cutoff).unwrap();
        let mut c = Circuit::compile(&prog, &CompileOptions::default()).unwrap();
        assert_eq!(c.param_count(), 54);
        let n_out = c.output_len();
        for case in fx["cases"].as_array().unwrap() {
            if case["variant"] != variant {
                continue;
            }
            let params = f64s(&case["params"]);
            let x = f64s(&case["x"]);
            c.bind_params(&params).unwrap();
            let mut out = vec![0.0; n_out];
            let mut jac = vec![0.0; n_out * 54];
            let mut jac_x = vec![0.0; n_out * 2];
            c.jacobian(&x, &mut out, &mut jac, Some(&mut jac_x))
                .unwrap();
            // expectations (1e-10)
            let want: Vec<f64> = [
                f64s(&case["X"]),
                f64s(&case["P"]),
                f64s(&case["var_X"]),
                f64s(&case["var_P"]),
                f64s(&case["mean_photon"]),
                vec![case["trace"].as_f64().unwrap()],
            ]
            .concat();
            for (i, (a, b)) in out.iter().zip(&want).enumerate() {
                assert!((a - b).abs() < 1e-10, "{variant} output {i}: {a} vs {b}");
            }
            // the plain forward pass agrees with the one inside the Jacobian
            let mut out2 = vec![0.0; n_out];
            c.eval(&x, &mut out2).unwrap();
            assert_eq!(out, out2);
            // ket (1e-10)
            let ket = c.final_state();
            for (i, amp) in case["ket"].as_array().unwrap().iter().enumerate() {
                let (re, im) = (amp[0].as_f64().unwrap(), amp[1].as_f64().unwrap());
                assert!(
                    (ket[i].re - re).abs() < 1e-10 && (ket[i].im - im).abs() < 1e-10,
                    "{variant} ket[{i}]"
                );
            }
            // gradients (1e-8): rows 0, 1 = <X_k>, rows 2, 3 = <P_k>
            for (row, key, keyx) in [(0, "grad_X", "grad_X_wrt_x"), (2, "grad_P", "grad_P_wrt_x")] {
                for mode in 0..2 {
                    let g = f64s(&case[key][mode]);
                    let r = &jac[(row + mode) * 54..(row + mode + 1) * 54];
                    for (j, (a, b)) in r.iter().zip(&g).enumerate() {
                        assert!(
                            (a - b).abs() < 1e-8,
                            "{variant} {key}[{mode}][{j}]: {a} vs {b} ({})",
                            case["grad_method"]
                        );
                    }
                    let gx = f64s(&case[keyx][mode]);
                    let rx = &jac_x[(row + mode) * 2..(row + mode + 1) * 2];
                    for (j, (a, b)) in rx.iter().zip(&gx).enumerate() {
                        assert!(
                            (a - b).abs() < 1e-8,
                            "{variant} {keyx}[{mode}][{j}]: {a} vs {b}"
                        );
                    }
                }
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 16);
}

mod random_programs {
    use super::*;
    use cvc::exec::build::{input, mean, num, param, var, ProgramBuilder};
    use cvc::ir::program::{Arg, BinaryOp, Expr, Func, ObservableKind, ParamInit, Program};
    use proptest::prelude::*;

    const N_PARAMS: usize = 6;

    /// A gate argument from a small recipe: param, param * input + const, sin(param), const.
    fn arg(kind: u8, p: usize, scale: f64) -> Arg {
        let e = match kind % 4 {
            0 => param(0, p),
            1 => Expr::Binary(
                BinaryOp::Add,
                Box::new(Expr::Binary(
                    BinaryOp::Mul,
                    Box::new(param(0, p)),
                    Box::new(input(0, p % 2)),
                )),
                Box::new(Expr::Const(0.1)),
            ),
            2 => Expr::Call(Func::Sin, vec![param(0, p)]),
            _ => return num(0.3 * scale),
        };
        Arg::Expr(Expr::Binary(
            BinaryOp::Mul,
            Box::new(Expr::Const(scale)),
            Box::new(e),
        ))
    }

    /// (gate, number of real args, modes, magnitude scale of the first arg)
    const GATES: &[(&str, usize, usize, f64)] = &[
        ("Dgate", 2, 1, 0.6),
        ("Sgate", 2, 1, 0.4),
        ("Rgate", 1, 1, 1.0),
        ("Kgate", 1, 1, 0.3),
        ("Vgate", 1, 1, 0.2),
        ("BSgate", 2, 2, 1.0),
        ("MZgate", 2, 2, 1.0),
        ("S2gate", 2, 2, 0.4),
        ("LossChannel", 1, 1, 0.0),
        ("Xgate", 1, 1, 0.8),
        ("Zgate", 1, 1, 0.8),
        ("Pgate", 1, 1, 0.5),
        ("CXgate", 1, 2, 0.5),
        ("CZgate", 1, 2, 0.5),
        ("CKgate", 1, 2, 0.5),
    ];

    fn program(modes: usize, cutoff: usize, spec: &[(usize, u8, u8, usize, usize)]) -> Program {
        let mut b = ProgramBuilder::new("random", modes, cutoff);
        b.input("x", 2);
        b.param("theta", N_PARAMS, ParamInit::Zeros);
        for &(gi, k0, k1, p, m) in spec {
            let (name, nargs, nm, scale) = GATES[gi % GATES.len()];
            let args = if name == "LossChannel" {
                // T in (0.5, 0.9): 0.7 + 0.2 sin(theta)
                vec![Arg::Expr(Expr::Binary(
                    BinaryOp::Add,
                    Box::new(Expr::Const(0.7)),
                    Box::new(Expr::Binary(
                        BinaryOp::Mul,
                        Box::new(Expr::Const(0.2)),
                        Box::new(Expr::Call(Func::Sin, vec![param(0, p % N_PARAMS)])),
                    )),
                ))]
            } else {
                let mut a = vec![arg(k0, p % N_PARAMS, scale)];
                if nargs == 2 {
                    a.push(arg(k1, (p + 1) % N_PARAMS, 1.0));
                }
                a
            };
            let modes_v: Vec<usize> = if nm == 1 || modes == 1 {
                if nm == 2 {
                    continue;
                }
                vec![m % modes]
            } else {
                let a = m % modes;
                vec![a, (a + 1 + (m / modes) % (modes - 1)) % modes]
            };
            b.op(name, args, &modes_v);
        }
        use ObservableKind::*;
        let last = modes - 1;
        b.output(
            "y",
            vec![
                mean(X(0)),
                mean(P(last)),
                var(X(last)),
                var(Quad(0, 0.7)),
                mean(N(0)),
                Expr::Binary(
                    BinaryOp::Mul,
                    Box::new(mean(Norm)),
                    Box::new(Expr::Call(Func::Cos, vec![mean(P(0))])),
                ),
            ],
        );
        b.build()
    }

    fn fd_check(prog: &Program, mixed: bool, params: &[f64], x: &[f64]) -> Vec<f64> {
        let opts = CompileOptions {
            mixed,
            ..CompileOptions::default()
        };
        let mut c = Circuit::compile(prog, &opts).unwrap();
        let n_out = c.output_len();
        c.bind_params(params).unwrap();
        let mut out = vec![0.0; n_out];
        let mut jac = vec![0.0; n_out * N_PARAMS];
        let mut jac_x = vec![0.0; n_out * 2];
        c.jacobian(x, &mut out, &mut jac, Some(&mut jac_x)).unwrap();
        assert_closed_forms_match_matrices(prog, &opts, params, x, &jac, &jac_x);
        let h = 1e-5;
        let mut eval = |p: &[f64], xx: &[f64]| {
            c.bind_params(p).unwrap();
            let mut o = vec![0.0; n_out];
            c.eval(xx, &mut o).unwrap();
            o
        };
        for j in 0..N_PARAMS + 2 {
            let (mut pa, mut pb, mut xa, mut xb) =
                (params.to_vec(), params.to_vec(), x.to_vec(), x.to_vec());
            if j < N_PARAMS {
                pa[j] += h;
                pb[j] -= h;
            } else {
                xa[j - N_PARAMS] += h;
                xb[j - N_PARAMS] -= h;
            }
            let (oa, ob) = (eval(&pa, &xa), eval(&pb, &xb));
            for i in 0..n_out {
                let fd = (oa[i] - ob[i]) / (2.0 * h);
                let an = if j < N_PARAMS {
                    jac[i * N_PARAMS + j]
                } else {
                    jac_x[i * 2 + j - N_PARAMS]
                };
                assert!(
                    (fd - an).abs() < 1e-6 * (1.0 + fd.abs()),
                    "mixed={mixed} out {i} wrt {j}: fd {fd} vs reverse {an}\n{prog:?}"
                );
            }
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 40,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20261213),
            ..ProptestConfig::default()
        })]
        #[test]
        fn reverse_mode_matches_finite_differences(
            modes in 1usize..=3,
            cutoff in 4usize..=6,
            spec in proptest::collection::vec(
                (0usize..15, any::<u8>(), any::<u8>(), 0usize..N_PARAMS, 0usize..6), 1..7),
            params in proptest::collection::vec(-1.0f64..1.0, N_PARAMS),
            x in proptest::collection::vec(-1.0f64..1.0, 2),
        ) {
            let prog = program(modes, cutoff, &spec);
            let has_loss = prog.ops.iter().any(|o| o.name == "LossChannel");
            let mixed_out = fd_check(&prog, true, &params, &x);
            if !has_loss {
                let pure_out = fd_check(&prog, false, &params, &x);
                // the density-matrix path reproduces the ket path
                for (a, b) in pure_out.iter().zip(&mixed_out) {
                    prop_assert!((a - b).abs() < 1e-10, "pure {a} vs mixed {b}");
                }
            }
        }
    }
}

/// Loss is exact in the truncated space (Kraus operators only lower photon numbers): the
/// trace is kept and the mean photon number of the lossy mode scales by T; the other mode is
/// untouched.
#[test]
fn loss_channel_keeps_trace_and_scales_photon_number() {
    use cvc::exec::build::{mean, num, ProgramBuilder};
    use cvc::ir::program::ObservableKind::*;
    let mk = |t: Option<f64>| {
        let mut b = ProgramBuilder::new("loss", 2, 8);
        b.op("Dgate", vec![num(0.5), num(0.3)], &[0]);
        b.op("Sgate", vec![num(0.2), num(0.0)], &[1]);
        b.op("BSgate", vec![num(0.4), num(0.1)], &[0, 1]);
        if let Some(t) = t {
            b.op("LossChannel", vec![num(t)], &[0]);
        }
        b.output("y", vec![mean(Norm), mean(N(0)), mean(N(1)), mean(X(1))]);
        b.build()
    };
    let run = |p| {
        let mut c = Circuit::compile(
            &p,
            &CompileOptions {
                mixed: true,
                ..Default::default()
            },
        )
        .unwrap();
        c.bind_params(&[]).unwrap();
        let mut o = vec![0.0; 4];
        c.eval(&[], &mut o).unwrap();
        o
    };
    let before = run(mk(None));
    let after = run(mk(Some(0.3)));
    assert!((after[0] - before[0]).abs() < 1e-12);
    assert!((after[1] - 0.3 * before[1]).abs() < 1e-12);
    assert!((after[2] - before[2]).abs() < 1e-12);
    assert!((after[3] - before[3]).abs() < 1e-12);
    assert!(before[1] > 0.1);
}

/// Every Blackbird corpus program (tests/fixtures/frontend/blackbird/) with a Strawberry Fields
/// `fock_reference` (tests/fixtures/exec/blackbird_fock.jsonl) runs through the `cvc run` path
/// to those values (1e-8). Every program must run (nothing unsupported) and match.
#[test]
fn blackbird_corpus_matches_fock_reference() {
    use cvc::exec::run::{run_program, RunError, RunOptions};
    use cvc::exec::ExecError;
    let dir = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/frontend/blackbird"
    );
    let manifest = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/exec/blackbird_fock.jsonl"
    ))
    .unwrap();
    let (mut ok, mut compared, mut skipped) = (0, 0, Vec::new());
    let mut failures = Vec::new();
    for line in manifest.lines() {
        let e: J = serde_json::from_str(line).unwrap();
        let file = e["file"].as_str().unwrap();
        let path = std::path::PathBuf::from(format!("{dir}/{file}"));
        let prog = match cvc::compile(&path, &cvc::Options::default()) {
            Ok(p) => p,
            Err(d) => {
                failures.push(format!(
                    "{file}: does not compile: {:?}",
                    d.first().map(|d| &d.message)
                ));
                continue;
            }
        };
        let r = &e["fock_reference"];
        let opts = RunOptions {
            cutoff: r["cutoff_dim"].as_u64().map(|c| c as usize),
            binds: e["bound_args"]
                .as_object()
                .unwrap()
                .iter()
                .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
                .collect(),
            ..RunOptions::default()
        };
        let rep = match run_program(&prog, &opts) {
            Ok(r) => r,
            Err(RunError::Exec(ExecError::Unsupported { op, why })) => {
                failures.push(format!("{file}: unsupported {op}: {why}"));
                skipped.push(op);
                continue;
            }
            Err(err) => {
                failures.push(format!("{file}: {err}"));
                continue;
            }
        };
        if r["trace"].is_string() {
            // SF itself returned NaN: nothing to compare against.
            continue;
        }
        compared += 1;
        // Three 3-mode programs apply a two-mode gate to modes (2, 0), which SF 0.23's numpy
        // Fock backend mis-applies (shared/reference/fock/README.md); they agree to ~1e-5 only.
        let suspect = ["005_random_fock", "027_random_fock", "029_random_fock"]
            .iter()
            .any(|s| file.contains(s));
        let tol = if suspect { 5e-3 } else { 1e-8 };
        let mut bad = Vec::new();
        let mut cmp = |what: &str, got: f64, want: f64| {
            if (got - want).abs() > tol {
                bad.push(format!("{what}: {got} vs {want}"));
            }
        };
        cmp("trace", rep.norm, r["trace"].as_f64().unwrap());
        for (k, m) in rep.modes.iter().enumerate() {
            cmp(
                &format!("x_mean[{k}]"),
                m.x,
                r["x_mean"][k].as_f64().unwrap(),
            );
            cmp(
                &format!("p_mean[{k}]"),
                m.p,
                r["p_mean"][k].as_f64().unwrap(),
            );
            cmp(
                &format!("x_var[{k}]"),
                m.var_x,
                r["x_var"][k].as_f64().unwrap(),
            );
            cmp(
                &format!("p_var[{k}]"),
                m.var_p,
                r["p_var"][k].as_f64().unwrap(),
            );
            cmp(
                &format!("mean_photon[{k}]"),
                m.n,
                r["mean_photon"][k].as_f64().unwrap(),
            );
        }
        if rep.modes.len() != r["modes"].as_u64().unwrap() as usize {
            bad.push(format!("{} modes vs {}", rep.modes.len(), r["modes"]));
        }
        if bad.is_empty() {
            ok += 1;
        } else {
            failures.push(format!("{file} ({:?}): {}", e["ops"], bad.join("; ")));
        }
    }
    eprintln!(
        "corpus: {ok} match, {} skipped (unsupported: {skipped:?})",
        skipped.len()
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(skipped.is_empty(), "unsupported: {skipped:?}");
    assert_eq!(ok, compared, "{ok} of {compared} programs matched");
    assert!(ok >= 84, "{ok} programs matched");
}

/// `cvc bench --format json` reports every figure as a positive, finite number of
/// microseconds (timings themselves are not asserted), with the requested settings.
#[test]
fn bench_subcommand_reports_positive_finite_figures() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "bench",
            "circuits/cartpole_single.cv",
            "--samples",
            "5",
            "--batch",
            "3",
            "--format",
            "json",
        ])
        .output()
        .expect("run cvc");
    assert!(
        out.status.success(),
        "cvc bench failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: J = serde_json::from_slice(&out.stdout).expect("bench prints JSON");
    for fig in ["forward", "grad", "batch_grad"] {
        for stat in ["", "_min", "_p10", "_p90", "_max"] {
            let key = format!("{fig}{stat}_us");
            let v = j[&key].as_f64().unwrap_or(f64::NAN);
            assert!(v.is_finite() && v > 0.0, "{key} = {v} in {j}");
        }
        let f = |s: &str| j[format!("{fig}{s}_us")].as_f64().unwrap_or(f64::NAN);
        assert!(f("_min") <= f("") && f("") <= f("_max"), "{fig}: {j}");
    }
    assert_eq!(j["cutoff"].as_u64(), Some(16));
    assert_eq!(j["batch"].as_u64(), Some(3));
    assert_eq!(j["samples"].as_u64(), Some(5));
    assert_eq!(j["params"].as_u64(), Some(42));

    // Bad settings are errors with a message, not panics.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["bench", "circuits/cartpole_single.cv", "--samples", "0"])
        .output()
        .expect("run cvc");
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--samples"));
}

/// Bound Rgate/Kgate fused into neighbouring dense gates (before and after them, chained, on
/// a mode that also carries input-dependent gates), after a product-state prefix on three
/// modes: outputs agree between the pure run (fusion + prefix) and the density-matrix run,
/// and the Jacobian agrees with central finite differences.
#[test]
fn fused_gates_and_product_prefix_keep_values_and_gradients() {
    let src = "name fuse\nversion 1.0\ntarget fock (cutoff_dim=6)\n\ninput s[2]\n\
               param th[12] ~ normal(0.0, 0.1)\n\n\
               Rgate(th[0]) | 0\nDgate(th[1], th[2]) | 0\nRgate(th[3]) | 0\nKgate(th[4]) | 0\n\
               Dgate(s[0], 0.4) | 1\nKgate(th[5]) | 2\nSgate(th[6], 0.1) | 2\n\
               BSgate(th[7], th[8]) | [0, 1]\nKgate(0.3) | 1\nRgate(th[9]) | 1\n\
               Sgate(0.2, th[10]) | 1\nDgate(s[1], 0) | 0\nRgate(th[11]) | 0\n\
               BSgate(0.5, 0.1) | [1, 2]\n\n\
               output y = [mean(X(0)), mean(P(1)), mean(N(2)), var(X(1))]\n";
    let checked = cvc::check_source("fuse.cv", src, &cvc::Options::default());
    let prog = checked.program.expect("program");
    let params: Vec<f64> = (0..12).map(|i| 0.35 * ((i as f64) * 1.7).sin()).collect();
    let x = [0.4, -0.3];
    let run = |mixed: bool| {
        let opts = CompileOptions {
            mixed,
            ..CompileOptions::default()
        };
        let (c, out, jac, _) = jacobian_at(&prog, &opts, &params, &x, false);
        (c, out, jac)
    };
    let (mut pure, out, jac) = run(false);
    let (_, out_m, jac_m) = run(true);
    for (a, b) in out.iter().zip(&out_m) {
        assert!((a - b).abs() < 1e-12, "pure {a} vs mixed {b}");
    }
    for (a, b) in jac.iter().zip(&jac_m) {
        assert!((a - b).abs() < 1e-10, "pure {a} vs mixed {b}");
    }
    assert_jacobian_matches_fd(&mut pure, &params, &x, &jac, "");
}

/// `prog` compiled with `opts` and bound to `params`, with its outputs and Jacobians by
/// params and (`inputs`) by inputs at `x`.
fn jacobian_at(
    prog: &cvc::ir::program::Program,
    opts: &CompileOptions,
    params: &[f64],
    x: &[f64],
    inputs: bool,
) -> (Circuit, Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut c = Circuit::compile(prog, opts).expect("compile");
    c.bind_params(params).expect("bind");
    let n_out = c.output_len();
    let mut out = vec![0.0; n_out];
    let mut jac = vec![0.0; n_out * params.len()];
    let mut jac_x = vec![0.0; if inputs { n_out * x.len() } else { 0 }];
    let ji = if inputs { Some(&mut jac_x[..]) } else { None };
    c.jacobian(x, &mut out, &mut jac, ji).expect("jacobian");
    (c, out, jac, jac_x)
}

/// The Jacobians (`jac` by params, `jac_x` by inputs) of `prog` compiled with `opts` equal,
/// to rounding, those of the same circuit differentiated through derivative matrices and
/// weights passes only (`closed_forms: false`): the closed forms of `exec::closed` against an
/// independent route.
fn assert_closed_forms_match_matrices(
    prog: &cvc::ir::program::Program,
    opts: &CompileOptions,
    params: &[f64],
    x: &[f64],
    jac: &[f64],
    jac_x: &[f64],
) {
    let opts = CompileOptions {
        closed_forms: false,
        ..opts.clone()
    };
    let (_, _, mj, mjx) = jacobian_at(prog, &opts, params, x, !jac_x.is_empty());
    for (what, a, b) in [("param", jac, &mj), ("input", jac_x, &mjx)] {
        let scale = 1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (i, (u, v)) in a.iter().zip(b.iter()).enumerate() {
            assert!(
                (u - v).abs() < 1e-11 * scale,
                "{what} Jacobian entry {i}: closed form {u} vs derivative matrix {v}"
            );
        }
    }
}

/// Closed-form derivatives (generators with the columns past the cutoff, conjugations,
/// diagonal factors fused on either side, two-mode phases) at cutoffs from 1 up, pure and
/// mixed, by params and inputs, against the derivative-matrix route.
#[test]
fn closed_form_derivatives_match_derivative_matrices_at_every_cutoff() {
    let src = "name closed\nversion 1.0\ntarget fock (cutoff_dim=6)\n\ninput s[2]\n\
               param th[14] ~ normal(0.0, 0.1)\n\n\
               Sgate(0.3, 0) | 0\nDgate(s[0], 0.2) | 1\n\
               BSgate(th[0], th[1]) | [0, 1]\nKgate(th[2]) | 0\nDgate(th[3], th[4]) | 0\n\
               Rgate(th[5]) | 0\nRgate(th[6]) | 1\nSgate(th[7], th[8]) | 1\nKgate(th[9]) | 1\n\
               Dgate(s[1] * th[10], 0.3) | 0\nBSgate(0.4, th[11]) | [1, 0]\n\
               Sgate(th[12] + s[0], 0) | 0\nRgate(th[13]) | 1\n\n\
               output y = [mean(X(0)), mean(P(1)), mean(N(0)), var(X(1)), mean(P(0))]\n";
    let checked = cvc::check_source("closed.cv", src, &cvc::Options::default());
    let prog = checked.program.expect("program");
    let params: Vec<f64> = (0..14)
        .map(|i| 0.4 * ((i as f64) * 1.3 + 0.2).sin())
        .collect();
    let x = [0.7, -0.5];
    for cutoff in [1, 2, 3, 4, 7, 12] {
        for mixed in [false, true] {
            let opts = CompileOptions {
                cutoff: Some(cutoff),
                mixed,
                ..CompileOptions::default()
            };
            let (_, _, jac, jac_x) = jacobian_at(&prog, &opts, &params, &x, true);
            assert!(
                jac.iter().any(|v| v.abs() > 1e-3),
                "cutoff {cutoff}: a zero Jacobian"
            );
            assert_closed_forms_match_matrices(&prog, &opts, &params, &x, &jac, &jac_x);
        }
    }
}

/// Every `jac[i * P + j] = d out[i] / d param[j]` against central finite differences
/// (h = 1e-5) of `c`'s outputs at `x`, re-binding `params` around each param.
fn assert_jacobian_matches_fd(c: &mut Circuit, params: &[f64], x: &[f64], jac: &[f64], what: &str) {
    let (n_out, np) = (c.output_len(), params.len());
    let h = 1e-5;
    for j in 0..np {
        let mut p = params.to_vec();
        let mut f = |v: f64| {
            p[j] = v;
            c.bind_params(&p).expect("bind");
            let mut o = vec![0.0; n_out];
            c.eval(x, &mut o).expect("eval");
            o
        };
        let (up, dn) = (f(params[j] + h), f(params[j] - h));
        for i in 0..n_out {
            let fd = (up[i] - dn[i]) / (2.0 * h);
            let an = jac[i * np + j];
            assert!(
                (fd - an).abs() < 1e-6 * (1.0 + fd.abs()),
                "{what} out {i} wrt th[{j}]: fd {fd} vs reverse {an}"
            );
        }
    }
}

/// Counts heap allocations of the current thread (tests run on several threads).
struct CountingAlloc;

thread_local! {
    static ALLOCS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Once compiled and bound, `eval`, `eval_vjp` allocate nothing, nor do `eval_vjp_batch` and
/// `eval_batch` once a batch of the largest size has run.
#[test]
fn evaluation_does_not_allocate() {
    let path = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/circuits/cartpole_reupload.cv"
    ));
    let prog = cvc::compile(path, &cvc::Options::default()).expect("program");
    let mut c = Circuit::compile(&prog, &CompileOptions::default()).expect("compile");
    let theta = cvc::ir::params::init_params(&prog, 3);
    c.bind_params(&theta).expect("bind");
    let n_out = c.output_len();
    let (mut out, cot) = (vec![0.0; n_out], vec![1.0; n_out]);
    let mut grad = vec![0.0; c.param_count()];
    let xs: Vec<f64> = (0..8).flat_map(|i| [0.1 * i as f64, -0.2]).collect();
    let (cots, mut outs) = (vec![1.0; 8 * n_out], vec![0.0; 8 * n_out]);
    // The batch buffers are sized on the first use of a batch size; smaller batches reuse them.
    c.eval_vjp_batch(&xs, &cots, &mut outs, &mut grad, None)
        .expect("batch");
    let mut gin = vec![0.0; 6];
    let before = ALLOCS.with(|n| n.get());
    for k in 0..5 {
        let x = [0.1 * k as f64, -0.3];
        c.eval(&x, &mut out).expect("eval");
        c.eval_vjp(&x, &cot, &mut out, &mut grad, None)
            .expect("vjp");
        c.eval_for_vjp(&x, &mut out).expect("eval_for_vjp");
        c.vjp(&cot, &mut grad).expect("vjp after the forward pass");
    }
    c.eval_vjp_batch(&xs, &cots, &mut outs, &mut grad, None)
        .expect("batch");
    let (x3, c3) = (&xs[..6], &cots[..3 * n_out]);
    c.eval_vjp_batch(x3, c3, &mut outs[..3 * n_out], &mut grad, Some(&mut gin))
        .expect("batch of 3");
    c.eval_batch(&xs, &mut outs).expect("eval_batch");
    c.eval_vjp_batch(&xs, &cots, &mut outs, &mut grad, None)
        .expect("batch");
    let after = ALLOCS.with(|n| n.get());
    assert_eq!(after - before, 0, "allocations during evaluation");
    // The counter sees this thread's allocations.
    let probe = std::hint::black_box(vec![0u8; 16]);
    assert!(ALLOCS.with(|n| n.get()) > after);
    drop(probe);
    assert!(out.iter().chain(&grad).all(|v| v.is_finite()));
}

/// The two paper circuits (`circuits/*.cv`) and a "mixed" program from `mixed_src`.
fn paper_circuits_and_mixed(mixed_src: &str) -> Vec<(String, cvc::ir::program::Program)> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("circuits");
    let mut progs = Vec::new();
    for name in ["cartpole_single.cv", "cartpole_reupload.cv"] {
        let prog = cvc::compile(&root.join(name), &cvc::Options::default()).expect("program");
        progs.push((name.to_string(), prog));
    }
    let checked = cvc::check_source("mix.cv", mixed_src, &cvc::Options::default());
    progs.push(("mixed".to_string(), checked.program.expect("program")));
    progs
}

/// `eval_vjp_batch` (and `eval_batch`) give outputs and a parameter gradient bit-identical
/// (`to_bits`) to a loop of `eval_vjp` (`eval`) over the same samples, accumulating into the
/// gradient in the same order: seeded training must reproduce whatever the batch path does.
#[test]
fn batch_is_bit_identical_to_single_evaluations() {
    let mixed_src = "name mix\nversion 1.0\ntarget fock (cutoff_dim=6)\n\ninput s[2]\n\
                     param th[8] ~ normal(0.0, 0.1)\n\n\
                     Sgate(0.3, 0) | 0\nDgate(s[0], 0.5) | 0\nDgate(s[1], 0) | 1\n\
                     BSgate(th[0], th[1]) | [0, 1]\nRgate(th[2]) | 0\nKgate(th[3]) | 1\n\
                     LossChannel(0.9) | 0\nSgate(th[4], th[5]) | 1\nDgate(s[0], th[6]) | 1\n\
                     BSgate(th[7], 0.2) | [0, 1]\nLossChannel(0.8) | 1\n\n\
                     output y = [mean(X(0)), mean(P(1)), var(X(1))]\n";
    let progs = paper_circuits_and_mixed(mixed_src);
    for (name, prog) in &progs {
        let mut c = Circuit::compile(prog, &CompileOptions::default()).expect("compile");
        if name == "mixed" {
            assert!(
                c.is_mixed(),
                "the loss channels make a density-matrix circuit"
            );
        }
        let theta = cvc::ir::params::init_params(prog, 5);
        c.bind_params(&theta).expect("bind");
        let (ni, no, np) = (c.input_count(), c.output_len(), c.param_count());
        for b in [1usize, 3, 8] {
            let xs: Vec<f64> = (0..b * ni)
                .map(|i| 1.3 * ((i as f64) * 0.77 + 0.1).sin())
                .collect();
            let cots: Vec<f64> = (0..b * no)
                .map(|i| ((i as f64) * 1.31 + 0.4).cos())
                .collect();
            // Start from a nonzero gradient: the batch adds into it.
            let g0: Vec<f64> = (0..np).map(|j| 1e-3 * j as f64).collect();
            let (mut outs, mut grad) = (vec![0.0; b * no], g0.clone());
            let mut gin = vec![0.5; b * ni];
            c.eval_vjp_batch(&xs, &cots, &mut outs, &mut grad, Some(&mut gin))
                .expect("batch");
            let (mut outs1, mut grad1) = (vec![0.0; b * no], g0.clone());
            let mut gin1 = vec![0.5; b * ni];
            for k in 0..b {
                c.eval_vjp(
                    &xs[k * ni..(k + 1) * ni],
                    &cots[k * no..(k + 1) * no],
                    &mut outs1[k * no..(k + 1) * no],
                    &mut grad1,
                    Some(&mut gin1[k * ni..(k + 1) * ni]),
                )
                .expect("vjp");
            }
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&outs), bits(&outs1), "{name} B={b}: outputs");
            assert_eq!(
                bits(&grad),
                bits(&grad1),
                "{name} B={b}: parameter gradient"
            );
            assert_eq!(bits(&gin), bits(&gin1), "{name} B={b}: input gradients");
            let mut fwd = vec![0.0; b * no];
            c.eval_batch(&xs, &mut fwd).expect("eval_batch");
            assert_eq!(bits(&fwd), bits(&outs1), "{name} B={b}: eval_batch outputs");
            assert!(grad.iter().all(|v| v.is_finite()));
        }
    }
}

/// The split form the trainer uses (`eval_for_vjp`, then `vjp` with a cotangent computed from
/// the outputs) gives the same bits as `eval_vjp`, and so does `eval_vjp` without input
/// gradients (which skips the input-only gates' derivative work) against the parameter part
/// of `eval_vjp` with them. `vjp` refuses to run on a stale or missing forward pass.
#[test]
fn split_forward_and_vjp_equal_eval_vjp() {
    // Dgate(s[0] + th[2], th[2]): an input-dependent gate that a param also feeds (its
    // phase alone would split off as param-only Rgates, `GateDef::real_phase`).
    let mixed_src = "name mix\nversion 1.0\ntarget fock (cutoff_dim=6)\n\ninput s[2]\n\
                     param th[4] ~ normal(0.0, 0.1)\n\n\
                     Sgate(0.3, 0) | 0\nDgate(s[1], 0) | 1\nBSgate(th[0], th[1]) | [0, 1]\n\
                     LossChannel(0.9) | 0\nDgate(s[0] + th[2], th[2]) | 1\nKgate(th[3]) | 0\n\n\
                     output y = [mean(X(0)), mean(N(1))]\n";
    let progs = paper_circuits_and_mixed(mixed_src);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (name, prog) in &progs {
        let mut c = Circuit::compile(prog, &CompileOptions::default()).expect("compile");
        c.bind_params(&cvc::ir::params::init_params(prog, 7))
            .expect("bind");
        let (ni, no, np) = (c.input_count(), c.output_len(), c.param_count());
        let (mut out, mut grad) = (vec![0.0; no], vec![0.0; np]);
        let cot: Vec<f64> = (0..no).map(|i| 0.7 - 0.4 * i as f64).collect();
        assert!(
            matches!(c.vjp(&cot, &mut grad), Err(cvc::exec::ExecError::NoForward)),
            "{name}: vjp right after bind_params"
        );
        for k in 0..4 {
            let x: Vec<f64> = (0..ni).map(|i| 0.3 * (k + i) as f64 - 0.4).collect();
            let g0: Vec<f64> = (0..np).map(|j| 1e-3 * j as f64).collect();
            let (mut out_a, mut grad_a) = (vec![0.0; no], g0.clone());
            c.eval_vjp(&x, &cot, &mut out_a, &mut grad_a, None)
                .expect("eval_vjp");
            let (mut out_b, mut grad_b) = (vec![0.0; no], g0.clone());
            c.eval_for_vjp(&x, &mut out_b).expect("eval_for_vjp");
            c.vjp(&cot, &mut grad_b).expect("vjp");
            assert_eq!(bits(&out_a), bits(&out_b), "{name}: outputs");
            assert_eq!(bits(&grad_a), bits(&grad_b), "{name}: split vjp");
            let (mut grad_c, mut gin) = (g0.clone(), vec![0.0; ni]);
            c.eval_vjp(&x, &cot, &mut out, &mut grad_c, Some(&mut gin))
                .expect("eval_vjp with input gradients");
            assert_eq!(bits(&grad_a), bits(&grad_c), "{name}: with input gradients");
            assert!(
                grad_a.iter().zip(&g0).any(|(a, b)| a != b),
                "{name}: some gradient"
            );
            // A plain `eval` keeps what `vjp` needs unless an input gate depends on a param.
            c.eval(&x, &mut out).expect("eval");
            let r = c.vjp(&cot, &mut grad);
            if name == "mixed" {
                assert!(matches!(r, Err(cvc::exec::ExecError::NoForward)), "{name}");
            } else {
                r.expect("vjp after eval");
            }
        }
        c.bind_params(&cvc::ir::params::init_params(prog, 8))
            .expect("bind");
        assert!(
            matches!(c.vjp(&cot, &mut grad), Err(cvc::exec::ExecError::NoForward)),
            "{name}: vjp after a new bind_params"
        );
    }
}

/// `float array NAME[rows, cols] =` lines for a row-major matrix.
fn bb_array(name: &str, rows: usize, cols: usize, a: &[f64]) -> String {
    let mut s = format!("float array {name}[{rows}, {cols}] =\n");
    for r in 0..rows {
        let row: Vec<String> = a[r * cols..(r + 1) * cols]
            .iter()
            .map(|x| format!("{x:e}"))
            .collect();
        s.push_str(&format!("    {}\n", row.join(", ")));
    }
    s
}

fn mat4(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut o = vec![0.0; 16];
    for i in 0..4 {
        for j in 0..4 {
            o[i * 4 + j] = (0..4).map(|k| a[i * 4 + k] * b[k * 4 + j]).sum();
        }
    }
    o
}

fn tr4(a: &[f64]) -> Vec<f64> {
    (0..16).map(|k| a[(k % 4) * 4 + k / 4]).collect()
}

/// Gaussian(V, r) preparations (hbar = 2, xxpp): (name, modes, V, r). One-mode pure
/// squeezed-like (diagonal and rotated, SF's two Squeezed shortcuts), one-mode thermal
/// V = (2n + 1) I (SF's Thermal shortcut), two-mode squeezed vacuum (pure, correlated) and a
/// mixed correlated two-mode V = S0 (D ⊕ D) S0^T (the general Williamson path).
fn gaussian_cases() -> Vec<(&'static str, usize, Vec<f64>, Vec<f64>)> {
    let sq = 0.15f64;
    let (a, b) = ((-2.0 * sq).exp(), (2.0 * sq).exp());
    let t = 0.4f64;
    let (ct, st) = (t.cos(), t.sin());
    // R diag(a, b) R^T for a rotation R by t.
    let rot = vec![
        a * ct * ct + b * st * st,
        (a - b) * ct * st,
        (a - b) * ct * st,
        a * st * st + b * ct * ct,
    ];
    let (ch, sh) = ((2.0 * sq).cosh(), (2.0 * sq).sinh());
    let tmsv = vec![
        ch, sh, 0.0, 0.0, sh, ch, 0.0, 0.0, 0.0, 0.0, ch, -sh, 0.0, 0.0, -sh, ch,
    ];
    // S0 = BS(0.5) Sgate(0.2 on mode 1) in xxpp; D = diag(1.3, 1.1).
    let (c, s) = (0.5f64.cos(), 0.5f64.sin());
    let bs = vec![
        c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c,
    ];
    let mut sqm = vec![0.0; 16];
    for (k, x) in [1.0, (-0.2f64).exp(), 1.0, 0.2f64.exp()].iter().enumerate() {
        sqm[k * 4 + k] = *x;
    }
    let s0 = mat4(&bs, &sqm);
    let mut dd = vec![0.0; 16];
    for (k, x) in [1.3, 1.1, 1.3, 1.1].iter().enumerate() {
        dd[k * 4 + k] = *x;
    }
    let mixed = mat4(&s0, &mat4(&dd, &tr4(&s0)));
    vec![
        ("squeezed_diag", 1, vec![a, 0.0, 0.0, b], vec![0.3, -0.2]),
        ("squeezed_rot", 1, rot, vec![-0.1, 0.25]),
        ("thermal", 1, vec![2.0, 0.0, 0.0, 2.0], vec![0.1, 0.4]),
        ("tmsv", 2, tmsv, vec![0.2, -0.1, 0.0, 0.3]),
        ("mixed2", 2, mixed, vec![0.3, 0.0, 0.0, -0.2]),
    ]
}

fn gaussian_source(modes: usize, v: &[f64], r: &[f64], body: &str) -> String {
    let d = 2 * modes;
    let mode_list: Vec<String> = (0..modes).map(|m| m.to_string()).collect();
    format!(
        "name g\nversion 1.0\ntarget fock (cutoff_dim=6)\n\n{}\n{}\nGaussian(V, r) | [{}]\n{body}",
        bb_array("V", d, d, v),
        bb_array("r", 1, d, r),
        mode_list.join(", ")
    )
}

/// Gaussian(V, r) through `cvc run` (the executor) gives the reference simulator's density
/// matrix statistics (same decomposition, 1e-10, also where truncation bites), and at a
/// cutoff where truncation is negligible the variances and means of V and r themselves.
#[test]
fn gaussian_preparation_matches_reference_and_covariance() {
    use cvc::exec::run::{run_program, RunOptions};
    use cvc::sim::dm::{run_dm, SimOp};
    use cvc::sim::observe::mode_stats_dm;
    use num_complex::Complex64 as C;
    for (what, modes, v, r) in gaussian_cases() {
        let src = gaussian_source(modes, &v, &r, "");
        let checked = cvc::check_source("t.xbb", &src, &cvc::Options::default());
        let prog = checked
            .program
            .unwrap_or_else(|| panic!("{what}: {:?}", checked.diagnostics));
        let d = 2 * modes;
        for (cutoff, exact) in [(6, false), (if modes == 1 { 30 } else { 22 }, true)] {
            let opts = RunOptions {
                cutoff: Some(cutoff),
                ..RunOptions::default()
            };
            let rep = run_program(&prog, &opts).unwrap_or_else(|e| panic!("{what}: {e}"));
            let op = SimOp {
                name: "Gaussian".into(),
                params: r.clone(),
                array: Some(v.iter().map(|&x| C::new(x, 0.0)).collect()),
                modes: (0..modes).collect(),
            };
            let dm = run_dm(&[op], modes, cutoff).unwrap();
            let tag = format!("{what} cutoff {cutoff}");
            assert_eq!(rep.modes.len(), modes, "{tag}");
            assert!((rep.norm - dm.trace()).abs() < 1e-10, "{tag}: norm");
            for (i, m) in rep.modes.iter().enumerate() {
                let s = mode_stats_dm(&dm, i);
                for (k, got, want) in [
                    ("x", m.x, s.mean_x),
                    ("p", m.p, s.mean_p),
                    ("var_x", m.var_x, s.var_x),
                    ("var_p", m.var_p, s.var_p),
                    ("n", m.n, s.mean_n),
                ] {
                    assert!(
                        (got - want).abs() < 1e-10,
                        "{tag} mode {i} {k}: {got} vs {want}"
                    );
                }
                if exact {
                    let (vx, vp) = (v[i * d + i], v[(modes + i) * d + modes + i]);
                    // <n> = (var_x + var_p + x^2 + p^2) / 4 - 1/2 (hbar = 2).
                    let (x, p) = (r[i], r[modes + i]);
                    let n = (vx + vp + x * x + p * p) / 4.0 - 0.5;
                    for (k, got, want) in [
                        ("x", m.x, x),
                        ("p", m.p, p),
                        ("var_x", m.var_x, vx),
                        ("var_p", m.var_p, vp),
                        ("n", m.n, n),
                    ] {
                        assert!(
                            (got - want).abs() < 1e-6,
                            "{tag} mode {i} {k}: {got} vs V/r {want}"
                        );
                    }
                    assert!((rep.norm - 1.0).abs() < 1e-6, "{tag}: norm {}", rep.norm);
                }
            }
        }
    }
}

/// Gates after a Gaussian(V, r) preparation stay differentiable: reverse-mode gradients
/// against central finite differences (pure and mixed preparations).
#[test]
fn gaussian_preparation_then_gates_gradients_match_finite_differences() {
    let body = "Dgate(th[0], 0.3) | 0\nSgate(th[1], th[2]) | 1\nBSgate(0.4, 0.1) | [0, 1]\n\n\
                output y = [mean(X(0)), mean(N(1)), var(P(0)), mean(P(1))]\n";
    for (what, modes, v, r) in gaussian_cases() {
        if modes != 2 {
            continue;
        }
        let src = gaussian_source(modes, &v, &r, body).replace(
            "\nfloat array V",
            "\nparam th[3] ~ normal(0.0, 0.1)\n\nfloat array V",
        );
        let checked = cvc::check_source("t.xbb", &src, &cvc::Options::default());
        let prog = checked
            .program
            .unwrap_or_else(|| panic!("{what}: {:?}\n{src}", checked.diagnostics));
        let mut c = Circuit::compile(&prog, &CompileOptions::default()).expect("compile");
        assert_eq!(c.is_mixed(), what == "mixed2", "{what}");
        let params = [0.25, 0.18, -0.4];
        c.bind_params(&params).unwrap();
        let n_out = c.output_len();
        let mut out = vec![0.0; n_out];
        let mut jac = vec![0.0; n_out * 3];
        c.jacobian(&[], &mut out, &mut jac, None).unwrap();
        assert!(jac.iter().all(|v| v.is_finite()), "{what}");
        assert_jacobian_matches_fd(&mut c, &params, &[], &jac, what);
    }
}

/// Bad Gaussian arguments are `BadArgument` errors naming the op, never panics.
#[test]
fn gaussian_preparation_rejects_bad_covariances() {
    use cvc::exec::ExecError;
    let mut reached = 0;
    for (what, modes, v, r) in [
        ("not positive", 1, vec![-1.0, 0.0, 0.0, 1.0], vec![0.0, 0.0]),
        ("not symmetric", 1, vec![1.0, 0.5, 0.0, 1.0], vec![0.0, 0.0]),
        (
            "wrong size",
            2,
            vec![1.0, 0.0, 0.0, 1.0],
            vec![0.0, 0.0, 0.0, 0.0],
        ),
        (
            "wrong means",
            1,
            vec![1.0, 0.0, 0.0, 1.0],
            vec![0.0, 0.0, 0.0],
        ),
    ] {
        let vd = (v.len() as f64).sqrt() as usize;
        let mode_list: Vec<String> = (0..modes).map(|m| m.to_string()).collect();
        let src = format!(
            "name g\nversion 1.0\ntarget fock (cutoff_dim=5)\n\n{}\n{}\nGaussian(V, r) | [{}]\n",
            bb_array("V", vd, vd, &v),
            bb_array("r", 1, r.len(), &r),
            mode_list.join(", ")
        );
        let checked = cvc::check_source("t.xbb", &src, &cvc::Options::default());
        let Some(prog) = checked.program else {
            // The front end already refused it: also fine (no panic).
            continue;
        };
        match Circuit::compile(&prog, &CompileOptions::default()) {
            Err(ExecError::BadArgument { op, why }) => {
                assert_eq!(op, "Gaussian", "{what}: {why}");
                assert!(!why.is_empty());
                reached += 1;
            }
            Err(e) => panic!("{what}: wrong error {e}"),
            Ok(_) => panic!("{what}: accepted"),
        }
    }
    // Positivity and symmetry are the executor's to check (the front end sees shapes only).
    assert!(reached >= 2, "{reached}");
}

/// A BSgate that is the circuit's first kernel (its angle's closed form needs the adjoint
/// application that the reverse pass otherwise skips for kernel 0; with a phase, the
/// executor splits it into Rgates around a real BSgate, so an Rgate comes first):
/// reverse-mode Jacobian against finite differences, pure and mixed (its conj kernel follows
/// it).
#[test]
fn first_kernel_beamsplitter_phase_gradient_matches_finite_differences() {
    let cases = [
        ("pure", "", "th[1]"),
        ("mixed", "LossChannel(0.8) | 1\n", "th[1]"),
        ("pure, no phase", "", "0"),
        ("mixed, no phase", "LossChannel(0.8) | 1\n", "0"),
    ];
    for (what, loss, phase) in cases {
        let src = format!(
            "name bs_first\nversion 1.0\ntarget fock (cutoff_dim=7)\n\n\
             param th[3] ~ normal(0.0, 0.1)\n\n\
             Catstate(0.6, 0.0) | 0\nBSgate(th[0], {phase}) | [0, 1]\nKgate(th[2]) | 1\n{loss}\n\
             output y = [var(X(1)), mean(P(0)), mean(N(1))]\n"
        );
        let checked = cvc::check_source("bs.cv", &src, &cvc::Options::default());
        let prog = checked
            .program
            .unwrap_or_else(|| panic!("{what}: {:?}", checked.diagnostics));
        // The trailing loss stays on the density matrix (not a moment map): the mixed path.
        let opts = CompileOptions {
            moment_maps: false,
            ..CompileOptions::default()
        };
        let mut c = Circuit::compile(&prog, &opts).expect("compile");
        assert_eq!(c.is_mixed(), what.starts_with("mixed"), "{what}");
        let params = [0.7, 0.45, 0.2];
        c.bind_params(&params).expect("bind");
        let n_out = c.output_len();
        let (mut out, mut jac) = (vec![0.0; n_out], vec![0.0; n_out * 3]);
        c.jacobian(&[], &mut out, &mut jac, None).expect("jacobian");
        assert!(jac[0].abs() > 1e-3, "{what}: the angle moves var(X(1))");
        if phase != "0" {
            assert!(jac[1].abs() > 1e-3, "{what}: the phase moves var(X(1))");
        }
        assert_jacobian_matches_fd(&mut c, &params, &[], &jac, what);
    }
}

/// `D(alpha) S(z)|0>` at cutoff `c`: the exact D and S matrices at cutoff 120 (their elements
/// are exact, `cvc::sim::gates`), multiplied there and only then truncated to `c`.
fn displaced_squeezed_truncated_once(args: [f64; 4], c: usize) -> Vec<num_complex::Complex64> {
    use cvc::sim::gates::{dgate, sgate};
    let big = 120;
    let zero = num_complex::Complex64::new(0.0, 0.0);
    let (mut d, mut s) = (vec![zero; big * big], vec![zero; big * big]);
    dgate::matrix(args[0], args[1], big, &mut d);
    sgate::matrix(args[2], args[3], big, &mut s);
    (0..c)
        .map(|m| (0..big).map(|k| d[m * big + k] * s[k * big]).sum())
        .collect()
}

/// `DisplacedSqueezed(1.0, 0.3, 0.5, 0.2) | 0` at cutoff 8 is the exact state truncated once:
/// var_p 2.627593 and trace 0.998175 (an independent exact engine, and Strawberry Fields 0.23,
/// which agrees), and the amplitudes of `D S|0>` formed at cutoff 120 and then truncated.
#[test]
fn displaced_squeezed_is_the_exact_state_truncated_once() {
    use cvc::exec::build::{mean, num, var, ProgramBuilder};
    use cvc::ir::program::ObservableKind::*;
    let args = [1.0, 0.3, 0.5, 0.2];
    let mut b = ProgramBuilder::new("ds", 1, 8);
    b.op(
        "DisplacedSqueezed",
        args.iter().map(|&v| num(v)).collect(),
        &[0],
    );
    b.output("y", vec![var(P(0)), mean(Norm)]);
    let mut c = Circuit::compile(&b.build(), &CompileOptions::default()).unwrap();
    c.bind_params(&[]).unwrap();
    let mut o = vec![0.0; 2];
    c.eval(&[], &mut o).unwrap();
    assert!((o[0] - 2.627593).abs() < 1e-6, "var_p {}", o[0]);
    assert!((o[1] - 0.998175).abs() < 1e-6, "trace {}", o[1]);
    let want = displaced_squeezed_truncated_once(args, 8);
    for (n, (a, w)) in c.final_state().iter().zip(&want).enumerate() {
        assert!((a - w).norm() < 1e-10, "amplitude {n}: {a} vs {w}");
    }
    // The reference simulator prepares the same state.
    let mut k = vec![num_complex::Complex64::new(0.0, 0.0); 8];
    cvc::sim::Prep::DisplacedSqueezed {
        r_d: args[0],
        phi_d: args[1],
        r_s: args[2],
        phi_s: args[3],
    }
    .ket(8, &mut k)
    .unwrap();
    for (n, (a, w)) in k.iter().zip(&want).enumerate() {
        assert!((a - w).norm() < 1e-10, "sim amplitude {n}: {a} vs {w}");
    }
}

/// The derivatives of DisplacedSqueezed with respect to its four real parameters (the
/// forward mode of its recurrence), pure and mixed, against central finite differences.
#[test]
fn displaced_squeezed_gradients_match_finite_differences() {
    use cvc::exec::build::{mean, param, var, ProgramBuilder};
    use cvc::ir::program::{Arg, ObservableKind::*, ParamInit};
    let mut b = ProgramBuilder::new("ds", 2, 9);
    b.param("th", 5, ParamInit::Zeros);
    let p = |i: usize| Arg::Expr(param(0, i));
    b.op("DisplacedSqueezed", (0..4).map(p).collect(), &[0]);
    b.op("BSgate", vec![p(4), cvc::exec::build::num(0.2)], &[0, 1]);
    b.output(
        "y",
        vec![mean(X(0)), mean(P(0)), var(P(0)), mean(N(1)), mean(Norm)],
    );
    let prog = b.build();
    let params = [0.7, -0.4, 0.35, 1.1, 0.3];
    for mixed in [false, true] {
        let opts = CompileOptions {
            mixed,
            ..CompileOptions::default()
        };
        let (mut c, _, jac, _) = jacobian_at(&prog, &opts, &params, &[], false);
        assert_jacobian_matches_fd(&mut c, &params, &[], &jac, "DisplacedSqueezed");
    }
}

/// A preparation's photon-number moments from its ket: (trace, var_x) with hbar = 2.
fn trace_and_var_x(k: &[num_complex::Complex64]) -> (f64, f64) {
    let c = k.len();
    let tr: f64 = k.iter().map(|z| z.norm_sqr()).sum();
    // x = a + a^+: <x> and <x^2> on the truncated ket.
    let mut ex = num_complex::Complex64::new(0.0, 0.0);
    let mut ex2 = num_complex::Complex64::new(0.0, 0.0);
    for n in 0..c {
        if n + 1 < c {
            ex += 2.0 * k[n].conj() * k[n + 1] * ((n + 1) as f64).sqrt();
        }
        if n + 2 < c {
            ex2 += 2.0 * k[n].conj() * k[n + 2] * (((n + 1) * (n + 2)) as f64).sqrt();
        }
        ex2 += k[n].norm_sqr() * (2 * n + 1) as f64;
    }
    (tr, ex2.re / tr - (ex.re / tr).powi(2))
}

/// Catstate's normalisation does not cancel: an odd cat of tiny alpha is |1> (trace 1, var_x
/// 3, exactly), at alpha = 1e-5 it matches the analytic odd-cat variance
/// `1 + 2 a^2 coth(a^2) + 2 a^2`, and at moderate alpha it is the normalised direct sum of the
/// two coherent states' amplitudes. Run through the executor (`cvc run`'s path).
#[test]
fn catstate_is_stable_for_small_alpha_and_exact_phases() {
    use cvc::exec::build::{mean, num, var, ProgramBuilder};
    use cvc::ir::program::ObservableKind::*;
    let run = |a: f64, phi: f64, p: f64, c: usize| {
        let mut b = ProgramBuilder::new("cat", 1, c);
        b.op("Catstate", vec![num(a), num(phi), num(p)], &[0]);
        b.output("y", vec![mean(Norm), var(X(0))]);
        let mut circ = Circuit::compile(&b.build(), &CompileOptions::default()).unwrap();
        circ.bind_params(&[]).unwrap();
        let mut o = vec![0.0; 2];
        circ.eval(&[], &mut o).unwrap();
        (o, circ.final_state().to_vec())
    };
    let (o, k) = run(3.785776915790096e-07, 0.0, 1.0, 10);
    assert!((o[0] - 1.0).abs() < 1e-12, "trace {}", o[0]);
    assert!((o[1] - 3.0).abs() < 1e-12, "var_x {}", o[1]);
    assert_eq!(
        k[0],
        num_complex::Complex64::new(0.0, 0.0),
        "no vacuum amplitude"
    );
    let a: f64 = 1e-5;
    let (o, _) = run(a, 0.0, 1.0, 10);
    let a2 = a * a;
    assert!((o[0] - 1.0).abs() < 1e-14, "trace {}", o[0]);
    let want = 1.0 + 2.0 * a2 / a2.tanh() + 2.0 * a2;
    assert!((o[1] - want).abs() < 1e-12, "var_x {} vs {want}", o[1]);
    // Moderate alpha, a generic and an integer parity: the direct sum of |alpha> and
    // e^{i pi p}|-alpha> (coherent amplitudes e^{-|a|^2/2} a^n / sqrt(n!)), normalised at
    // cutoff 60 where both coherent states are complete to rounding.
    for (a, phi, p) in [(1.3, 0.4, 0.3), (0.9, -1.1, 1.0), (1.7, 2.0, 0.0)] {
        let c = 12;
        let (_, k) = run(a, phi, p, c);
        let alpha = num_complex::Complex64::from_polar(a, phi);
        let ph = num_complex::Complex64::from_polar(1.0, std::f64::consts::PI * p);
        let big = 60;
        let mut direct = Vec::with_capacity(big);
        let mut pow = num_complex::Complex64::new((-0.5 * a * a).exp(), 0.0);
        for n in 0..big {
            if n > 0 {
                pow = pow * alpha / (n as f64).sqrt();
            }
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            direct.push(pow + ph * pow * sign);
        }
        let norm: f64 = direct.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
        for n in 0..c {
            let w = direct[n] / norm;
            assert!(
                (k[n] - w).norm() < 1e-13,
                "cat({a}, {phi}, {p}) amplitude {n}"
            );
        }
        let (tr, _) = trace_and_var_x(&k);
        assert!(tr < 1.0 && tr > 0.99, "truncated trace {tr}");
    }
}

/// ThermalLossChannel in the executor equals the reference density-matrix simulator's
/// (`sim::dm::thermal_loss`), keeps the trace where truncation loses nothing, moves the mean
/// photon number to `T n + (1 - T) nbar`, and refuses params (not differentiable).
#[test]
fn thermal_loss_channel_runs_and_matches_the_reference_simulator() {
    use cvc::exec::build::{mean, num, param, ProgramBuilder};
    use cvc::ir::program::{Arg, ObservableKind::*, ParamInit};
    use cvc::sim::dm::{run_dm, SimOp};
    let (t, nbar, c) = (0.6, 0.3, 14);
    let mut b = ProgramBuilder::new("tl", 2, c);
    b.op("Dgate", vec![num(0.5), num(0.3)], &[0]);
    b.op("BSgate", vec![num(0.4), num(0.1)], &[0, 1]);
    b.op("ThermalLossChannel", vec![num(t), num(nbar)], &[0]);
    b.output("y", vec![mean(Norm), mean(N(0)), mean(N(1))]);
    // On the density matrix (a trailing channel is otherwise a map on the moments, which
    // tests/noise.rs compares with this path).
    let on_rho = CompileOptions {
        moment_maps: false,
        ..CompileOptions::default()
    };
    let mut circ = Circuit::compile(&b.build(), &on_rho).unwrap();
    circ.bind_params(&[]).unwrap();
    let mut o = vec![0.0; 3];
    circ.eval(&[], &mut o).unwrap();
    let op = |name: &str, params: Vec<f64>, modes: Vec<usize>| SimOp {
        name: name.to_string(),
        params,
        array: None,
        modes,
    };
    let ops = [
        op("Dgate", vec![0.5, 0.3], vec![0]),
        op("BSgate", vec![0.4, 0.1], vec![0, 1]),
    ];
    let before = run_dm(&ops, 2, c).unwrap();
    let mut all = ops.to_vec();
    all.push(op("ThermalLossChannel", vec![t, nbar], vec![0]));
    let after = run_dm(&all, 2, c).unwrap();
    let rho = circ.final_state();
    assert_eq!(rho.len(), after.data.len());
    let diff = rho
        .iter()
        .zip(&after.data)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(diff < 1e-13, "executor vs reference: {diff}");
    // Mean photon numbers from the reference state before the channel.
    let n_of = |dm: &cvc::sim::DensityMatrix, mode: usize| {
        let dim = dm.dim();
        let s = if mode == 0 { c } else { 1 };
        (0..dim)
            .map(|i| ((i / s) % c) as f64 * dm.data[i * dim + i].re)
            .sum::<f64>()
    };
    let n0 = n_of(&before, 0);
    assert!((o[0] - 1.0).abs() < 1e-9, "trace {}", o[0]);
    assert!(
        (o[1] - (t * n0 + (1.0 - t) * nbar)).abs() < 1e-8,
        "n0 {}",
        o[1]
    );
    assert!((o[2] - n_of(&before, 1)).abs() < 1e-12);
    // The same channel as a map on the pure state's moments gives the same outputs, up to what
    // the truncated density matrix loses to the cutoff (4e-12 of trace here; the map, acting
    // on the moments, loses nothing).
    let mut mapped = Circuit::compile(&b.build(), &CompileOptions::default()).unwrap();
    mapped.bind_params(&[]).unwrap();
    let mut om = vec![0.0; 3];
    mapped.eval(&[], &mut om).unwrap();
    for (a, b) in o.iter().zip(&om) {
        assert!((a - b).abs() < 1e-9, "density matrix {a} vs moment map {b}");
    }
    // Params reaching it are refused with a reason.
    let mut b = ProgramBuilder::new("tl", 1, 6);
    b.param("th", 1, ParamInit::Zeros);
    b.op(
        "ThermalLossChannel",
        vec![Arg::Expr(param(0, 0)), num(0.1)],
        &[0],
    );
    b.output("y", vec![mean(N(0))]);
    let err = Circuit::compile(&b.build(), &CompileOptions::default())
        .err()
        .expect("refused");
    assert!(err.to_string().contains("derivatives"), "{err}");
}

/// Every registered primitive gate that provides derivatives, taken from the registry (so a
/// new primitive is checked without editing this test): the executor's reverse-mode
/// Jacobian with respect to each of its real parameters against central finite differences,
/// on a displaced, squeezed state, on the ket and on the density matrix.
#[test]
fn every_registered_primitive_gate_differentiates_as_finite_differences_say() {
    use cvc::exec::build::{mean, num, param, var, ProgramBuilder};
    use cvc::ir::program::{Arg, ObservableKind::*, ParamInit};
    use cvc::sema::gates::{lookup, OpKind, ParamKind};
    use cvc::sim::gates::catalogue::PRIMITIVES;
    let mut checked = Vec::new();
    for def in PRIMITIVES
        .iter()
        .filter(|d| d.derivatives && !d.preparation)
    {
        let Some(row) = lookup(def.name).filter(|r| r.kind == OpKind::Gate) else {
            continue;
        };
        let reals = row
            .params
            .iter()
            .filter(|p| p.kind == ParamKind::Real)
            .count();
        assert_eq!(reals, row.params.len(), "{}: non-real parameters", def.name);
        let modes = def.form.modes();
        let mut b = ProgramBuilder::new("one_gate", modes, 6);
        b.param("theta", reals, ParamInit::Zeros);
        for m in 0..modes {
            b.op("Sgate", vec![num(0.2), num(0.0)], &[m]);
            b.op("Dgate", vec![num(0.3 + 0.1 * m as f64), num(0.4)], &[m]);
        }
        let args = (0..reals).map(|i| Arg::Expr(param(0, i))).collect();
        let all: Vec<usize> = (0..modes).collect();
        b.op(def.name, args, &all);
        let last = modes - 1;
        b.output(
            "y",
            vec![mean(X(0)), mean(P(last)), var(X(last)), mean(N(0))],
        );
        let prog = b.build();
        // Small values keep the state inside the cutoff; distinct ones make every parameter
        // matter (a zero phase can hide a wrong derivative).
        let params: Vec<f64> = (0..reals).map(|i| 0.15 + 0.1 * i as f64).collect();
        for mixed in [false, true] {
            let opts = CompileOptions {
                mixed,
                ..CompileOptions::default()
            };
            let mut c =
                Circuit::compile(&prog, &opts).unwrap_or_else(|e| panic!("{}: {e}", def.name));
            let n_out = c.output_len();
            c.bind_params(&params).unwrap();
            let (mut out, mut jac) = (vec![0.0; n_out], vec![0.0; n_out * reals]);
            c.jacobian(&[], &mut out, &mut jac, None).unwrap();
            let what = format!("{} (mixed {mixed})", def.name);
            assert_jacobian_matches_fd(&mut c, &params, &[], &jac, &what);
        }
        checked.push(def.name);
    }
    // The registry's differentiable gates, as of writing; a new one joins this list by itself.
    for name in [
        "Dgate", "Sgate", "Rgate", "Kgate", "Vgate", "BSgate", "MZgate", "S2gate", "CKgate",
    ] {
        assert!(checked.contains(&name), "{name} not checked: {checked:?}");
    }
}
