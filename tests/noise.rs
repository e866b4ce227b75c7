//! The noise model: where its pass puts channels, the trailing channels' moment maps against
//! the density-matrix path (values and Jacobians to 1e-12), the thermal-loss channel against
//! closed-form moments of a displaced thermal state, and shot sampling through the maps.

use cvc::exec::{Circuit, CompileOptions};
use cvc::ir::noise::{apply, Cause, LossPer, NoiseModel};
use cvc::ir::params::init_params;
use cvc::ir::program::Program;

fn program(text: &str) -> Program {
    let c = cvc::check_source("t.cv", text, &cvc::Options::default());
    let msgs: Vec<String> = c.diagnostics.iter().map(|d| d.message.clone()).collect();
    c.program
        .unwrap_or_else(|| panic!("does not compile: {msgs:?}"))
}

/// Outputs and Jacobians (params, inputs) of `p` at `x`.
fn eval(p: &Program, maps: bool, x: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>, bool) {
    let opts = CompileOptions {
        moment_maps: maps,
        ..CompileOptions::default()
    };
    let mut c = Circuit::compile(p, &opts).expect("compiles");
    let theta = init_params(p, 3);
    c.bind_params(&theta).expect("binds");
    let n = c.output_len();
    let mut out = vec![0.0; n];
    let mut jac = vec![0.0; n * c.param_count()];
    let mut jac_x = vec![0.0; n * c.input_count()];
    c.jacobian(x, &mut out, &mut jac, Some(&mut jac_x))
        .expect("evaluates");
    (out, jac, jac_x, c.is_mixed())
}

fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + y.abs()),
            "{what}[{i}]: {x} vs {y} (diff {:e})",
            (x - y).abs()
        );
    }
}

/// Moment maps and the density matrix agree; returns whether the mapped circuit stayed pure.
fn maps_match_density_matrix(p: &Program, x: &[f64]) -> bool {
    let (o1, j1, jx1, mixed1) = eval(p, true, x);
    let (o0, j0, jx0, mixed0) = eval(p, false, x);
    assert!(mixed0, "the reference must run on a density matrix");
    assert_close(&o1, &o0, 1e-12, "outputs");
    assert_close(&j1, &j0, 1e-12, "d out / d theta");
    assert_close(&jx1, &jx0, 1e-12, "d out / d input");
    // The gradients are not trivially zero.
    assert!(j0.iter().any(|v| v.abs() > 1e-3));
    !mixed1
}

const TWO_MODE: &str = "\
name two
version 1.0
target fock (cutoff_dim=9)
input s[2]
param th[6] ~ normal(0.0, 0.3)
Sgate(0.3, 0.1) | 0
Dgate(0.4 * s[0], 0.2) | 1
BSgate(th[0], th[1]) | [0, 1]
Dgate(th[2], th[3]) | 0
Kgate(th[4]) | 1
Rgate(th[5]) | 0
output y = [mean(X(0)), var(P(1)), mean(N(0)), var(N(1)), mean(Quad(1, 0.7)), var(X(0)), norm()]
";

const LAYERED: &str = "\
name layered
version 1.0
target fock (cutoff_dim=7)
input s[2]
param th[2, 4] ~ normal(0.0, 0.3)
for int l in 0:2
    Dgate(0.3 * s[0], 0) | 0
    Dgate(0.3 * s[1], 1.0) | 1
    BSgate(th[l, 0], th[l, 1]) | [0, 1]
    Sgate(th[l, 2], 0) | 0
    Kgate(th[l, 3]) | 1
output y = [mean(P(0)), mean(X(1)), var(X(0)), mean(N(1))]
";

#[test]
fn layer_loss_goes_after_each_outermost_loop_iteration_on_every_mode() {
    let p = program(LAYERED);
    let model = NoiseModel {
        loss: 0.1,
        detector_efficiency: 0.8,
        ..NoiseModel::default()
    };
    let noisy = apply(&p, &model).unwrap();
    let inserted: Vec<_> = noisy.ops.iter().filter(|o| o.inserted.is_some()).collect();
    // 2 layers x 2 modes of loss, 2 observed modes of detector loss.
    assert_eq!(inserted.len(), 6);
    for (i, op) in noisy.ops.iter().enumerate() {
        let Some(ins) = op.inserted else { continue };
        let after = ins.after.expect("follows an op");
        assert!(after < i);
        match ins.cause {
            Cause::LayerLoss => {
                assert_eq!(noisy.ops[after].name, "Kgate");
                assert_eq!(op.name, "LossChannel");
            }
            Cause::Detector => assert!(i >= noisy.ops.len() - 2),
            Cause::GateLoss => panic!("no per-gate loss asked for"),
        }
    }
    // Per gate: one channel per mode of each of the 10 gates (BSgate: two).
    let per_gate = NoiseModel {
        loss: 0.1,
        loss_per: LossPer::Gate,
        ..NoiseModel::default()
    };
    let noisy = apply(&p, &per_gate).unwrap();
    let n = noisy.ops.iter().filter(|o| o.inserted.is_some()).count();
    assert_eq!(n, 2 * (4 + 2));
    // A noiseless model leaves the program as it is; bad settings are errors.
    assert_eq!(apply(&p, &NoiseModel::default()).unwrap(), p);
    for bad in [
        NoiseModel {
            loss: 1.5,
            ..NoiseModel::default()
        },
        NoiseModel {
            detector_efficiency: -0.1,
            ..NoiseModel::default()
        },
        NoiseModel {
            thermal_n: f64::NAN,
            ..NoiseModel::default()
        },
        NoiseModel {
            shots: 1,
            ..NoiseModel::default()
        },
    ] {
        assert!(apply(&p, &bad).is_err(), "{bad:?}");
    }
}

#[test]
fn trailing_pure_loss_as_moment_maps_matches_the_density_matrix() {
    let p = program(TWO_MODE);
    let x = [0.7, -1.1];
    // Detector efficiency alone, loss at the end of the (one-layer) circuit, and both.
    for (loss, eta) in [(0.0, 0.9), (0.2, 1.0), (0.05, 0.7)] {
        let model = NoiseModel {
            loss,
            detector_efficiency: eta,
            ..NoiseModel::default()
        };
        let noisy = apply(&p, &model).unwrap();
        assert!(
            maps_match_density_matrix(&noisy, &x),
            "trailing loss must not force a density matrix"
        );
    }
}

#[test]
fn channels_written_in_the_file_compose_with_the_inserted_ones() {
    let text = TWO_MODE.replace(
        "Rgate(th[5]) | 0\n",
        "Rgate(th[5]) | 0\nLossChannel(0.6) | 1\nLossChannel(0.9) | 0\nLossChannel(0.8) | 1\n",
    );
    let p = program(&text);
    assert!(maps_match_density_matrix(&p, &[0.3, 0.5]));
    let noisy = apply(
        &p,
        &NoiseModel {
            detector_efficiency: 0.85,
            ..NoiseModel::default()
        },
    )
    .unwrap();
    assert!(maps_match_density_matrix(&noisy, &[0.3, 0.5]));
}

#[test]
fn loss_between_gates_stays_on_the_density_matrix_and_detectors_are_mapped() {
    let p = program(LAYERED);
    let model = NoiseModel {
        loss: 0.1,
        detector_efficiency: 0.9,
        ..NoiseModel::default()
    };
    let noisy = apply(&p, &model).unwrap();
    // The first layer's loss is followed by gates: still mixed, and the trailing ones mapped.
    assert!(!maps_match_density_matrix(&noisy, &[0.4, -0.8]));
}

/// `<x>`, `<n>`, `var(n)` of `D(alpha)|0>` (alpha real) after thermal loss `(t, nth)`: a
/// displaced thermal state with amplitude `sqrt(t) alpha` and occupation `(1 - t) nth`.
fn displaced_thermal(alpha: f64, t: f64, nth: f64) -> (f64, f64, f64, f64) {
    let nb = (1.0 - t) * nth;
    let b2 = t * alpha * alpha;
    let var_x = t + (1.0 - t) * (2.0 * nth + 1.0);
    (
        2.0 * t.sqrt() * alpha,
        b2 + nb,
        nb * (nb + 1.0) + b2 * (2.0 * nb + 1.0),
        var_x,
    )
}

#[test]
fn thermal_loss_matches_the_displaced_thermal_state() {
    let (alpha, t, nth) = (0.5, 0.8, 0.3);
    // With var(N) the thermal channel stays on the density matrix (the executor's
    // superoperator); without it, it becomes a moment map.
    for (outputs, mapped) in [
        ("[mean(X(0)), mean(N(0)), var(N(0)), var(X(0))]", false),
        ("[mean(X(0)), mean(N(0)), var(X(0))]", true),
    ] {
        // The fock backend's table refuses ThermalLossChannel in a file (SF 0.23 lacks it);
        // the noise pass inserts it (loss into a warm bath, at the end of a one-layer circuit).
        let text = format!(
            "name th\nversion 1.0\ntarget fock (cutoff_dim=40)\n\
             Dgate({alpha}, 0) | 0\noutput y = {outputs}\n"
        );
        let model = NoiseModel {
            loss: 1.0 - t,
            thermal_n: nth,
            ..NoiseModel::default()
        };
        let p = apply(&program(&text), &model).unwrap();
        assert_eq!(p.ops.last().unwrap().name, "ThermalLossChannel");
        let mut c = Circuit::compile(&p, &CompileOptions::default()).unwrap();
        assert_eq!(c.is_mixed(), !mapped);
        c.bind_params(&[]).unwrap();
        let mut out = vec![0.0; c.output_len()];
        c.eval(&[], &mut out).unwrap();
        let (x, n, var_n, var_x) = displaced_thermal(alpha, t, nth);
        let want: Vec<f64> = if mapped {
            vec![x, n, var_x]
        } else {
            vec![x, n, var_n, var_x]
        };
        assert_close(&out, &want, 1e-9, outputs);
    }
}

#[test]
fn shots_through_trailing_loss_estimate_the_lossy_moments() {
    use rand::SeedableRng;
    let p = program(TWO_MODE);
    let model = NoiseModel {
        loss: 0.3,
        detector_efficiency: 0.8,
        ..NoiseModel::default()
    };
    let noisy = apply(&p, &model).unwrap();
    let mut c = Circuit::compile(&noisy, &CompileOptions::default()).unwrap();
    assert!(!c.is_mixed());
    c.bind_params(&init_params(&noisy, 3)).unwrap();
    let mut exact = vec![0.0; c.output_len()];
    c.eval(&[0.7, -1.1], &mut exact).unwrap();
    let mut est = vec![0.0; c.output_len()];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let shots = 200_000;
    c.shot_outputs(shots, &mut rng, &mut est).unwrap();
    // Standard errors at 2e5 shots are ~3e-3 for these moments; 5 sigma (norm: exact).
    for (i, (e, x)) in est.iter().zip(&exact).enumerate() {
        assert!((e - x).abs() < 0.02, "output {i}: estimate {e}, exact {x}");
    }
}
