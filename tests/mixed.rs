//! The density-matrix path on the lossy paper circuits (loss per layer and per gate, pure and
//! thermal baths): final states and outputs against the reference simulator `sim::dm` to
//! 1e-12, and reverse-mode Jacobians (params and inputs) against central finite differences.

use cvc::exec::{Circuit, CompileOptions};
use cvc::ir::expr::eval_expr;
use cvc::ir::noise::{apply, LossPer, NoiseModel};
use cvc::ir::params::init_params;
use cvc::ir::program::{Arg, Expr, Program, Value};
use cvc::sim::dm::{run_dm, SimOp};
use num_complex::Complex64 as C;

/// Cutoff of these checks: small enough for the finite differences to be cheap, large enough
/// that the truncated gates are far from the identity.
const CUTOFF: usize = 7;

fn paper(file: &str, noise: &NoiseModel) -> Program {
    let path = format!("{}/circuits/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("circuit file");
    let c = cvc::check_source(&path, &text, &cvc::Options::default());
    let p = c.program.expect("the paper circuit compiles");
    apply(&p, noise).expect("valid noise model")
}

/// The lossy programs under test: both paper circuits, loss per layer and per gate, pure loss
/// and a thermal bath.
fn cases() -> Vec<(String, Program)> {
    let mut out = Vec::new();
    for file in ["cartpole_single.cv", "cartpole_reupload.cv"] {
        for per in [LossPer::Layer, LossPer::Gate] {
            // The thermal case's name ends in "n_th=0.2" (see the reference test). A thermal
            // bath after every gate: the same kernels as after every layer, but slow to bind
            // (each channel's superoperator takes c^2 runs of the reference channel), so per
            // layer only.
            let baths: &[f64] = if per == LossPer::Layer {
                &[0.0, 0.2]
            } else {
                &[0.0]
            };
            for &thermal_n in baths {
                let noise = NoiseModel {
                    loss: 0.1,
                    loss_per: per,
                    thermal_n,
                    ..NoiseModel::default()
                };
                out.push((
                    format!("{file} {per:?} n_th={thermal_n}"),
                    paper(file, &noise),
                ));
            }
        }
    }
    out
}

/// Nontrivial parameters (the circuits' own initialiser scaled up) and an input.
fn point(p: &Program) -> (Vec<f64>, Vec<f64>) {
    let theta: Vec<f64> = init_params(p, 11).iter().map(|t| 4.0 * t).collect();
    (theta, vec![0.4, -0.9])
}

/// The program's ops with their arguments evaluated at `theta`, `x`, for the reference
/// simulator (one param array and one input array, as in the paper circuits).
fn sim_ops(p: &Program, theta: &[f64], x: &[f64]) -> Vec<SimOp> {
    assert_eq!(p.params.len(), 1);
    assert_eq!(p.inputs.len(), 1);
    p.ops
        .iter()
        .map(|op| {
            let params = op
                .args
                .iter()
                .map(|a| match a {
                    Arg::Value(Value::Float(v)) => *v,
                    Arg::Value(Value::Int(v)) => *v as f64,
                    Arg::Expr(e) => eval_expr(e, &mut |leaf| match leaf {
                        Expr::Param { index, .. } => theta[*index],
                        Expr::Input { index, .. } => x[*index],
                        other => panic!("unexpected leaf {other:?}"),
                    }),
                    other => panic!("unexpected argument {other:?}"),
                })
                .collect();
            SimOp {
                name: op.name.clone(),
                params,
                array: None,
                modes: op.modes.clone(),
            }
        })
        .collect()
}

/// `<p_k> = 2 Im <a_k>` (hbar = 2) of a density matrix, `Tr(rho a_k) = sum_j sqrt(n_k(j))
/// rho[j][j - e_k]`.
fn mean_p(rho: &[C], modes: usize, c: usize, k: usize) -> f64 {
    let d = c.pow(modes as u32);
    let stride = c.pow((modes - 1 - k) as u32);
    let mut a = C::new(0.0, 0.0);
    for j in 0..d {
        let n = (j / stride) % c;
        if n > 0 {
            a += rho[j * d + j - stride] * (n as f64).sqrt();
        }
    }
    2.0 * a.im
}

fn compile(p: &Program, maps: bool) -> Circuit {
    let opts = CompileOptions {
        cutoff: Some(CUTOFF),
        moment_maps: maps,
        ..CompileOptions::default()
    };
    Circuit::compile(p, &opts).expect("compiles")
}

#[test]
fn lossy_paper_circuits_match_the_reference_density_matrix() {
    for (what, p) in cases() {
        let (theta, x) = point(&p);
        let reference = run_dm(&sim_ops(&p, &theta, &x), p.modes, CUTOFF).expect("reference");
        // Every channel on the density matrix: the final states agree entry by entry.
        let mut c = compile(&p, false);
        assert!(c.is_mixed(), "{what}");
        c.bind_params(&theta).unwrap();
        let mut out = vec![0.0; c.output_len()];
        c.eval(&x, &mut out).unwrap();
        let rho = c.final_state();
        assert_eq!(rho.len(), reference.data.len(), "{what}");
        let diff = rho
            .iter()
            .zip(&reference.data)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(diff < 1e-12, "{what}: final state vs reference {diff:e}");
        let trace: f64 = (0..reference.dim())
            .map(|i| reference.data[i * reference.dim() + i].re)
            .sum();
        // The re-uploading circuit loses most of its norm to this small cutoff; the state is
        // still compared entry by entry.
        assert!(
            trace > 0.01 && trace <= 1.0 + 1e-12,
            "{what}: trace {trace}"
        );
        let check = |out: &[f64], how: &str| {
            for (k, o) in out.iter().enumerate() {
                let want = mean_p(&reference.data, p.modes, CUTOFF, k);
                assert!(
                    (o - want).abs() < 1e-12,
                    "{what} ({how}): logit {k}: {o} vs reference {want}"
                );
            }
            let big = out.iter().map(|o| o.abs()).fold(0.0, f64::max);
            assert!(big > 1e-2, "{what}: trivial logits {out:?}");
        };
        check(&out, "density matrix");
        // The default compilation, trailing channels as moment maps: exact on the truncated
        // state for pure loss (a thermal bath's maps give the untruncated channel's moments,
        // tests/noise.rs).
        if !what.ends_with("n_th=0.2") {
            let mut c = compile(&p, true);
            c.bind_params(&theta).unwrap();
            c.eval(&x, &mut out).unwrap();
            check(&out, "moment maps");
        }
    }
}

#[test]
fn lossy_paper_circuit_gradients_match_central_differences() {
    // Step 1e-5: the truncation error h^2 f'''/6 and the rounding error eps |f| / h are both
    // below 1e-9 for these outputs of order one.
    let h = 1e-5;
    for (what, p) in cases() {
        for maps in [true, false] {
            let (theta, x) = point(&p);
            let mut c = compile(&p, maps);
            c.bind_params(&theta).unwrap();
            let (n, np, ni) = (c.output_len(), c.param_count(), c.input_count());
            let mut out = vec![0.0; n];
            let mut jac = vec![0.0; n * np];
            let mut jac_x = vec![0.0; n * ni];
            c.jacobian(&x, &mut out, &mut jac, Some(&mut jac_x))
                .unwrap();
            let mut eval = |theta: &[f64], x: &[f64]| {
                c.bind_params(theta).unwrap();
                let mut o = vec![0.0; n];
                c.eval(x, &mut o).unwrap();
                o
            };
            let mut worst: f64 = 0.0;
            // Every fifth parameter (each gate kind and layer is among them): a rebinding per
            // difference, and binding a thermal channel is slow.
            for j in (0..np).step_by(5) {
                let (mut tp, mut tm) = (theta.clone(), theta.clone());
                tp[j] += h;
                tm[j] -= h;
                let (op, om) = (eval(&tp, &x), eval(&tm, &x));
                for i in 0..n {
                    let fd = (op[i] - om[i]) / (2.0 * h);
                    let an = jac[i * np + j];
                    worst = worst.max((fd - an).abs());
                    assert!(
                        (fd - an).abs() < 1e-7,
                        "{what} maps={maps}: d out[{i}] / d theta[{j}]: fd {fd} vs {an}"
                    );
                }
            }
            for j in 0..ni {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += h;
                xm[j] -= h;
                let (op, om) = (eval(&theta, &xp), eval(&theta, &xm));
                for i in 0..n {
                    let fd = (op[i] - om[i]) / (2.0 * h);
                    let an = jac_x[i * ni + j];
                    assert!(
                        (fd - an).abs() < 1e-7,
                        "{what} maps={maps}: d out[{i}] / d x[{j}]: fd {fd} vs {an}"
                    );
                }
            }
            // The derivatives are not all (near) zero: the check has something to compare.
            assert!(jac.iter().any(|d| d.abs() > 1e-2), "{what}: flat Jacobian");
            assert!(worst < 1e-7, "{what}: {worst:e}");
        }
    }
}

/// The pure head (gates before the first channel run on the ket) against the same circuit
/// with no head: a channel of transmissivity 1 written first, so every gate runs on the
/// density matrix.
#[test]
fn pure_head_matches_the_all_density_matrix_path() {
    let noise = NoiseModel {
        loss: 0.1,
        loss_per: LossPer::Layer,
        ..NoiseModel::default()
    };
    let p = paper("cartpole_reupload.cv", &noise);
    let mut q = p.clone();
    let mut first = q.ops[0].clone();
    first.name = "LossChannel".to_string();
    first.args = vec![Arg::Value(Value::Float(1.0))];
    first.kwargs.clear();
    first.modes = vec![0];
    q.ops.insert(0, first);
    let (theta, x) = point(&p);
    let run = |p: &Program| {
        let mut c = compile(p, false);
        c.bind_params(&theta).unwrap();
        let n = c.output_len();
        let (mut out, mut jac) = (vec![0.0; n], vec![0.0; n * c.param_count()]);
        c.jacobian(&x, &mut out, &mut jac, None).unwrap();
        (out, jac)
    };
    let ((o1, j1), (o2, j2)) = (run(&p), run(&q));
    for (a, b) in o1.iter().zip(&o2).chain(j1.iter().zip(&j2)) {
        assert!((a - b).abs() < 1e-12, "head {a} vs none {b}");
    }
}
