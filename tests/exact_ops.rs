//! The exact operators (`Operators::Exact`, `cvc::sim::gates::exact`) against matrix
//! exponentials of their generators at a large cutoff, truncated only at the end, and the
//! distance of Strawberry Fields' truncated decompositions from them.

use cvc::exec::build::{mean, num, param, ProgramBuilder};
use cvc::exec::{Circuit, CompileOptions, Operators};
use cvc::ir::program::{Arg, ObservableKind::*, ParamInit, Value};
use cvc::sim::gates::{dgate, exact, vgate};
use cvc::sim::linalg::sym_eigen;
use num_complex::Complex64 as C;

const ZERO: C = C::new(0.0, 0.0);

fn opts(operators: Operators, cutoff: usize) -> CompileOptions {
    CompileOptions {
        cutoff: Some(cutoff),
        operators,
        ..CompileOptions::default()
    }
}

/// The executor's matrix of one op on `k` modes at cutoff `c`: column `n` is the final state
/// of `Fock(n_0) | 0; ...; op`, row-major `out[m * c^k + n]`.
fn executor_matrix(op: &str, args: Vec<Arg>, k: usize, c: usize, operators: Operators) -> Vec<C> {
    let d = c.pow(k as u32);
    let mut u = vec![ZERO; d * d];
    for n in 0..d {
        let mut b = ProgramBuilder::new("one", k, c);
        for mode in 0..k {
            let digit = (n / c.pow((k - 1 - mode) as u32)) % c;
            b.op("Fock", vec![Arg::Value(Value::Int(digit as i64))], &[mode]);
        }
        let modes: Vec<usize> = (0..k).collect();
        b.op(op, args.clone(), &modes);
        b.output("y", vec![mean(Norm)]);
        let mut circ = Circuit::compile(&b.build(), &opts(operators, c)).expect("compile");
        circ.bind_params(&[]).expect("bind");
        let mut o = [0.0];
        circ.eval(&[], &mut o).expect("eval");
        for (m, z) in circ.final_state().iter().enumerate() {
            u[m * d + n] = *z;
        }
    }
    u
}

fn max_diff(a: &[C], b: &[C]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
}

/// `exp(h)` of a complex `n x n` matrix: scaling and squaring of the Taylor series.
fn expm(n: usize, h: &[C]) -> Vec<C> {
    let norm = h.iter().map(|z| z.norm()).sum::<f64>();
    let mut sq = 0;
    let mut scale = 1.0;
    while norm * scale > 0.1 {
        scale *= 0.5;
        sq += 1;
    }
    let a: Vec<C> = h.iter().map(|z| z * scale).collect();
    let mul = |x: &[C], y: &[C]| {
        let mut r = vec![ZERO; n * n];
        for i in 0..n {
            for l in 0..n {
                let xil = x[i * n + l];
                if xil != ZERO {
                    for j in 0..n {
                        r[i * n + j] += xil * y[l * n + j];
                    }
                }
            }
        }
        r
    };
    let mut out = vec![ZERO; n * n];
    let mut term = vec![ZERO; n * n];
    for i in 0..n {
        out[i * n + i] = C::new(1.0, 0.0);
        term[i * n + i] = C::new(1.0, 0.0);
    }
    for k in 1..30 {
        term = mul(&term, &a).into_iter().map(|z| z / k as f64).collect();
        for (o, t) in out.iter_mut().zip(&term) {
            *o += t;
        }
    }
    for _ in 0..sq {
        out = mul(&out, &out);
    }
    out
}

/// Eigenpairs of the truncated `x = a + a^+` at cutoff `l` (row-major, column k the k-th).
fn position_eigen(l: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; l * l];
    for n in 1..l {
        x[(n - 1) * l + n] = (n as f64).sqrt();
        x[n * l + n - 1] = (n as f64).sqrt();
    }
    sym_eigen(l, &x)
}

/// `exp(i s x^2 / 4)` with `x^2` built and exponentiated (eigen) at cutoff 200, truncated to `c`.
fn pgate_by_exponential(s: f64, c: usize) -> Vec<C> {
    let l = 200;
    let mut x2 = vec![0.0; l * l];
    for m in 0..l {
        x2[m * l + m] = (2 * m + 1) as f64;
        if m + 2 < l {
            let v = (((m + 1) * (m + 2)) as f64).sqrt();
            x2[m * l + m + 2] = v;
            x2[(m + 2) * l + m] = v;
        }
    }
    let (vals, vecs) = sym_eigen(l, &x2);
    let mut u = vec![ZERO; c * c];
    for k in 0..l {
        let w = C::from_polar(1.0, s * vals[k] / 4.0);
        for i in 0..c {
            for j in 0..c {
                u[i * c + j] += w * vecs[i * l + k] * vecs[j * l + k];
            }
        }
    }
    u
}

#[test]
fn pgate_exact_matches_the_exponential_of_its_generator() {
    for (s, c) in [(0.4, 8), (-1.3, 10), (2.0, 6)] {
        let want = pgate_by_exponential(s, c);
        let got = executor_matrix("Pgate", vec![num(s)], 1, c, Operators::Exact);
        let d = max_diff(&got, &want);
        assert!(d < 1e-10, "Pgate({s}) at cutoff {c}: {d}");
        // SF's reading (Sgate then Rgate) is the same operator up to the global phase
        // <0|P|0> / |<0|P|0>| = e^{i atan(s/2)/2}: the Rgate between is diagonal, so its
        // truncation costs nothing.
        let sf = executor_matrix("Pgate", vec![num(s)], 1, c, Operators::Sf);
        let ph = C::from_polar(1.0, 0.5 * (0.5 * s).atan());
        let sf: Vec<C> = sf.iter().map(|z| z * ph).collect();
        assert!(max_diff(&sf, &want) < 1e-10, "Pgate({s}) SF reading");
    }
}

#[test]
fn vgate_exact_matches_the_exponential_of_its_generator() {
    // At cutoff 220 the exponential is converged to 1e-13 for |gamma| <= 0.3 but only to
    // 4e-9 at gamma = 0.8; at 400 to 3e-13 for all three.
    let big = vgate::VgateBasis::new(400);
    let l = 400;
    for (gamma, c) in [(0.3, 8), (-0.8, 6), (0.1, 10)] {
        let mut full = vec![ZERO; l * l];
        vgate::matrix(gamma, &big, &mut full);
        let want: Vec<C> = (0..c * c).map(|i| full[(i / c) * l + i % c]).collect();
        let got = executor_matrix("Vgate", vec![num(gamma)], 1, c, Operators::Exact);
        let d = max_diff(&got, &want);
        assert!(d < 1e-10, "Vgate({gamma}) at cutoff {c}: {d}");
        let sf = executor_matrix("Vgate", vec![num(gamma)], 1, c, Operators::Sf);
        let off = max_diff(&sf, &want);
        assert!(
            off > 1e-4,
            "SF's truncated x^3 differs at cutoff {c}: {off}"
        );
    }
}

/// `CX(s) = exp(-i s x_0 p_1 / 2)` from the eigenbasis of `x_0` at cutoff 200: on `x_0 = l`
/// it is the displacement `D(s l / 2)` of mode 1 (exact elements), so
/// `<m0 m1|CX|n0 n1> = sum_k V[m0, k] V[n0, k] D(s l_k / 2)[m1, n1]`; CZ(s) likewise with
/// `exp(i s l x_1 / 2) = D(i s l / 2)`.
fn two_mode_by_spectrum(s: f64, c: usize, cz: bool) -> Vec<C> {
    let l = 200;
    let (vals, vecs) = position_eigen(l);
    let d = c * c;
    let mut u = vec![ZERO; d * d];
    let mut dm = vec![ZERO; c * c];
    for k in 0..l {
        let phi = if cz { std::f64::consts::FRAC_PI_2 } else { 0.0 };
        dgate::matrix(0.5 * s * vals[k], phi, c, &mut dm);
        for m0 in 0..c {
            for n0 in 0..c {
                let w = vecs[m0 * l + k] * vecs[n0 * l + k];
                for m1 in 0..c {
                    for n1 in 0..c {
                        u[(m0 * c + m1) * d + n0 * c + n1] += w * dm[m1 * c + n1];
                    }
                }
            }
        }
    }
    u
}

#[test]
fn cx_and_cz_exact_match_the_spectral_exponential_and_sf_reading_is_off() {
    for (s, c) in [(0.28, 6usize), (-0.9, 7), (1.5, 5)] {
        for cz in [false, true] {
            let (a, b) = if cz {
                exact::cz_map(s)
            } else {
                exact::cx_map(s)
            };
            let mut got = vec![ZERO; c.pow(4)];
            exact::gaussian_unitary(&a, &b, 2, c, false, &mut got);
            let want = two_mode_by_spectrum(s, c, cz);
            let d = max_diff(&got, &want);
            assert!(d < 1e-10, "cz {cz} s {s} cutoff {c}: {d}");
        }
    }
    // SF's reading of CXgate(0.28) at cutoff 6 (beamsplitters and squeezers, truncated in
    // between) against the exact operator; the SF reading at cutoff 40, truncated to 6, is
    // the exact one (the convention check).
    let (a, b) = exact::cx_map(0.28);
    let mut ex6 = vec![ZERO; 6usize.pow(4)];
    exact::gaussian_unitary(&a, &b, 2, 6, false, &mut ex6);
    let sf6 = executor_matrix("CXgate", vec![num(0.28)], 2, 6, Operators::Sf);
    let off = max_diff(&sf6, &ex6);
    let vacuum = (0..36)
        .map(|m| (sf6[m * 36] - ex6[m * 36]).norm())
        .fold(0.0, f64::max);
    println!("CXgate(0.28), cutoff 6: max |SF - exact| = {off:.3e}, on the vacuum {vacuum:.3e}");
    assert!(vacuum > 1e-3 && vacuum < 1e-2, "{vacuum}");
    let c = 24;
    let big = executor_matrix("CXgate", vec![num(0.28)], 2, c, Operators::Sf);
    let trunc: Vec<C> = (0..36 * 36)
        .map(|i| {
            let (m, n) = (i / 36, i % 36);
            big[((m / 6) * c + m % 6) * c * c + (n / 6) * c + n % 6]
        })
        .collect();
    assert!(
        max_diff(&trunc, &ex6) < 1e-10,
        "SF reading converges to the exact CX"
    );
}

#[test]
fn passive_three_mode_exact_matches_the_sector_exponential() {
    // W = exp(i H), H Hermitian; U = exp(i sum H_ij a_i^+ a_j) conserves the photon number,
    // so each sector N (every state of N photons, none cut) is exponentiated exactly.
    let h = hermitian_3x3();
    let w = interferometer_3x3();
    let c: usize = 6;
    let mut got = vec![ZERO; c.pow(6)];
    exact::gaussian_unitary(&w, &[ZERO; 9], 3, c, true, &mut got);
    let d = c * c * c;
    let mut want = vec![ZERO; d * d];
    for n_tot in 0..=3 * (c - 1) {
        let states: Vec<[usize; 3]> = (0..=n_tot)
            .flat_map(|a| (0..=n_tot - a).map(move |b| [a, b, n_tot - a - b]))
            .collect();
        let k = states.len();
        let index = |s: &[usize; 3]| states.iter().position(|t| t == s);
        let mut g = vec![ZERO; k * k];
        for (col, st) in states.iter().enumerate() {
            for i in 0..3 {
                for j in 0..3 {
                    if st[j] == 0 {
                        continue;
                    }
                    let mut t = *st;
                    let mut amp = (t[j] as f64).sqrt();
                    t[j] -= 1;
                    t[i] += 1;
                    amp *= (t[i] as f64).sqrt();
                    let row = index(&t).expect("same sector");
                    g[row * k + col] += C::new(0.0, 1.0) * h[i * 3 + j] * amp;
                }
            }
        }
        let u = expm(k, &g);
        let flat = |s: &[usize; 3]| (s[0] * c + s[1]) * c + s[2];
        for (r, sr) in states.iter().enumerate() {
            for (q, sq) in states.iter().enumerate() {
                if sr.iter().chain(sq).all(|&v| v < c) {
                    want[flat(sr) * d + flat(sq)] = u[r * k + q];
                }
            }
        }
    }
    let diff = max_diff(&got, &want);
    assert!(diff < 1e-10, "exact passive vs sector exponential: {diff}");
    // SF's reading: the beamsplitter mesh, truncated between beamsplitters.
    let array = cvc::ir::program::Array {
        dtype: cvc::ir::program::ScalarType::Complex,
        shape: vec![3, 3],
        data: w.clone(),
    };
    let sf = executor_matrix(
        "Interferometer",
        vec![Arg::Value(Value::Array(array.clone()))],
        3,
        c,
        Operators::Sf,
    );
    let off = max_diff(&sf, &want);
    println!("3x3 interferometer, cutoff {c}: max |SF - exact| = {off:.3e}");
    assert!(off > 1e-8, "{off}");
    // Under `Exact` the executor runs the exact operator (one dense matrix on three axes).
    let ex = executor_matrix(
        "Interferometer",
        vec![Arg::Value(Value::Array(array))],
        3,
        c,
        Operators::Exact,
    );
    let diff = max_diff(&ex, &want);
    assert!(diff < 1e-10, "executor's exact Interferometer: {diff}");
}

/// The executor's exact CXgate and CZgate (a dense matrix on two axes) against the spectral
/// exponential at cutoff 200, truncated once.
#[test]
fn executor_runs_cx_and_cz_exactly() {
    for (s, c) in [(0.28, 6usize), (-0.9, 5)] {
        for cz in [false, true] {
            let name = if cz { "CZgate" } else { "CXgate" };
            let got = executor_matrix(name, vec![num(s)], 2, c, Operators::Exact);
            let want = two_mode_by_spectrum(s, c, cz);
            let d = max_diff(&got, &want);
            assert!(d < 1e-10, "{name}({s}) cutoff {c}: {d}");
        }
    }
}

/// A joint gate on reversed and non-adjacent modes of a pure and a mixed state, with
/// gradients flowing through it to the gates before: the final state against the exact
/// matrix applied by hand, the mixed run's observables against the pure run's, the
/// reverse-mode Jacobian against central differences.
#[test]
fn exact_joint_gates_on_any_modes_pure_mixed_and_gradients() {
    let c = 5;
    let mut b = ProgramBuilder::new("j", 3, c);
    b.param("th", 2, ParamInit::Zeros);
    let p = |i: usize| Arg::Expr(param(0, i));
    b.op("Dgate", vec![p(0), num(0.3)], &[0]);
    b.op("Sgate", vec![p(1), num(0.0)], &[2]);
    b.op("CXgate", vec![num(0.7)], &[2, 0]);
    b.op("CZgate", vec![num(-0.4)], &[0, 2]);
    b.output(
        "y",
        vec![mean(X(0)), mean(P(2)), mean(N(0)), mean(N(2)), mean(Norm)],
    );
    let prog = b.build();
    let params = [0.35, 0.2];
    // By hand: the product state D|0> (x) |0> (x) S|0>, then CX on (2, 0), CZ on (0, 2).
    let d = c * c;
    let (mut dm, mut sm) = (vec![ZERO; d], vec![ZERO; d]);
    dgate::matrix(params[0], 0.3, c, &mut dm);
    cvc::sim::gates::sgate::matrix(params[1], 0.0, c, &mut sm);
    let mut psi = vec![ZERO; c * c * c]; // index (n0 c + n1) c + n2
    for n0 in 0..c {
        for n2 in 0..c {
            psi[n0 * d + n2] = dm[n0 * c] * sm[n2 * c];
        }
    }
    let apply = |psi: &[C], u: &[C], first: usize| -> Vec<C> {
        // `u` on (mode first, the other of 0 and 2), mode 1 untouched (it stays vacuum).
        let mut out = vec![ZERO; psi.len()];
        let at = |a: usize, b: usize| if first == 0 { a * d + b } else { b * d + a };
        for ma in 0..c {
            for mb in 0..c {
                for na in 0..c {
                    for nb in 0..c {
                        out[at(ma, mb)] += u[(ma * c + mb) * d + na * c + nb] * psi[at(na, nb)];
                    }
                }
            }
        }
        out
    };
    let (cx, cz) = (
        two_mode_by_spectrum(0.7, c, false),
        two_mode_by_spectrum(-0.4, c, true),
    );
    let want = apply(&apply(&psi, &cx, 2), &cz, 0);
    let mut pure = Circuit::compile(&prog, &opts(Operators::Exact, c)).expect("compile");
    pure.bind_params(&params).expect("bind");
    let mut o_pure = vec![0.0; pure.output_len()];
    pure.eval(&[], &mut o_pure).expect("eval");
    let diff = max_diff(pure.final_state(), &want);
    assert!(
        diff < 1e-10,
        "final state against the exact matrices: {diff}"
    );
    for mixed in [false, true] {
        let o = CompileOptions {
            mixed,
            ..opts(Operators::Exact, c)
        };
        let mut circ = Circuit::compile(&prog, &o).expect("compile");
        circ.bind_params(&params).expect("bind");
        let n_out = circ.output_len();
        let mut out = vec![0.0; n_out];
        let mut jac = vec![0.0; n_out * params.len()];
        circ.jacobian(&[], &mut out, &mut jac, None)
            .expect("jacobian");
        for (a, b) in out.iter().zip(&o_pure) {
            assert!((a - b).abs() < 1e-12, "mixed {mixed}: {a} vs pure {b}");
        }
        assert_jacobian_matches_fd(&mut circ, &params, &jac, &format!("mixed {mixed}"));
    }
}

/// The reverse-mode Jacobian `jac` (`n_out x params.len()`, from `circ.jacobian` at `params`)
/// against central differences of `circ.eval`; `what` names the case in a failure.
fn assert_jacobian_matches_fd(circ: &mut Circuit, params: &[f64], jac: &[f64], what: &str) {
    let n_out = circ.output_len();
    let h = 1e-5;
    for j in 0..params.len() {
        let mut f = |v: f64| {
            let mut q = params.to_vec();
            q[j] = v;
            circ.bind_params(&q).expect("bind");
            let mut o = vec![0.0; n_out];
            circ.eval(&[], &mut o).expect("eval");
            o
        };
        let (up, dn) = (f(params[j] + h), f(params[j] - h));
        for i in 0..n_out {
            let fd = (up[i] - dn[i]) / (2.0 * h);
            let an = jac[i * params.len() + j];
            assert!(
                (fd - an).abs() < 1e-7 * (1.0 + fd.abs()),
                "{what} out {i} wrt th[{j}]: fd {fd} vs reverse {an}"
            );
        }
    }
}

/// Under `Exact`: a parametrised CXgate runs as the same exact operator as a constant one
/// (its own matrix, rebuilt at binding); a two-mode GaussianTransform is refused with the
/// way out; `sf` stays the default.
#[test]
fn exact_refuses_what_it_cannot_run_and_keeps_sf_reading_by_default() {
    for cz in [false, true] {
        let name = if cz { "CZgate" } else { "CXgate" };
        let mut b = ProgramBuilder::new("cx", 2, 6);
        b.param("th", 1, ParamInit::Zeros);
        b.op("Dgate", vec![num(0.5), num(0.4)], &[1]);
        b.op("Sgate", vec![num(0.3), num(0.1)], &[0]);
        b.op(name, vec![Arg::Expr(param(0, 0))], &[1, 0]);
        b.output("y", vec![mean(X(1))]);
        let p = b.build();
        let mut by_param = Circuit::compile(&p, &opts(Operators::Exact, 6)).expect("compile");
        by_param.bind_params(&[0.28]).expect("bind");
        let mut o = [0.0];
        by_param.eval(&[], &mut o).expect("eval");
        let mut b = ProgramBuilder::new("cx", 2, 6);
        b.op("Dgate", vec![num(0.5), num(0.4)], &[1]);
        b.op("Sgate", vec![num(0.3), num(0.1)], &[0]);
        b.op(name, vec![num(0.28)], &[1, 0]);
        b.output("y", vec![mean(X(1))]);
        let mut constant =
            Circuit::compile(&b.build(), &opts(Operators::Exact, 6)).expect("compile");
        constant.bind_params(&[]).expect("bind");
        constant.eval(&[], &mut o).expect("eval");
        let diff = max_diff(by_param.final_state(), constant.final_state());
        assert!(diff < 1e-14, "{name}: parametrised vs constant {diff}");
        assert!(Circuit::compile(&p, &opts(Operators::Sf, 6)).is_ok());
    }
    let s = cvc::ir::program::Array {
        dtype: cvc::ir::program::ScalarType::Float,
        shape: vec![4, 4],
        data: (0..16)
            .map(|i| C::new(if i % 5 == 0 { 1.0 } else { 0.0 }, 0.0))
            .collect(),
    };
    let mut b = ProgramBuilder::new("gt", 2, 4);
    b.op(
        "GaussianTransform",
        vec![Arg::Value(Value::Array(s))],
        &[0, 1],
    );
    b.output("y", vec![mean(Norm)]);
    let err = Circuit::compile(&b.build(), &opts(Operators::Exact, 4))
        .err()
        .expect("refused");
    assert!(err.to_string().contains("--operators sf"), "{err}");
    assert_eq!(CompileOptions::default().operators, Operators::Sf);
}

/// Reverse-mode gradients through the exact Pgate and Vgate against central differences.
#[test]
fn exact_pgate_and_vgate_gradients_match_finite_differences() {
    let mut b = ProgramBuilder::new("pv", 2, 9);
    b.param("th", 4, ParamInit::Zeros);
    let p = |i: usize| Arg::Expr(param(0, i));
    b.op("Dgate", vec![num(0.4), num(0.2)], &[0]);
    b.op("Pgate", vec![p(0)], &[0]);
    b.op("Vgate", vec![p(1)], &[0]);
    b.op("BSgate", vec![p(2), num(0.3)], &[0, 1]);
    b.op("Vgate", vec![p(3)], &[1]);
    b.output(
        "y",
        vec![mean(X(0)), mean(P(0)), mean(N(1)), mean(P(1)), mean(Norm)],
    );
    let prog = b.build();
    let params = [0.6, 0.25, 0.4, -0.3];
    for mixed in [false, true] {
        let o = CompileOptions {
            mixed,
            ..opts(Operators::Exact, 9)
        };
        let mut c = Circuit::compile(&prog, &o).expect("compile");
        c.bind_params(&params).expect("bind");
        let n_out = c.output_len();
        let mut out = vec![0.0; n_out];
        let mut jac = vec![0.0; n_out * params.len()];
        c.jacobian(&[], &mut out, &mut jac, None).expect("jacobian");
        assert_jacobian_matches_fd(&mut c, &params, &jac, &format!("mixed {mixed}"));
    }
}

/// Reverse-mode derivatives through every exact operator that takes a real argument (CXgate
/// and CZgate by `dU/ds = G U`, Pgate, Vgate), params and an input, with a constant 3x3
/// Interferometer (the exact passive kernel) in between, on a pure and a mixed state: the
/// Jacobians against central differences with step 1e-5, to 1e-7 (relative above 1).
#[test]
fn exact_gates_gradients_match_finite_differences() {
    let c = 6;
    let mut b = ProgramBuilder::new("g", 3, c);
    b.input("x", 1);
    b.param("th", 5, ParamInit::Zeros);
    let p = |i: usize| Arg::Expr(param(0, i));
    b.op("Dgate", vec![num(0.4), num(0.2)], &[0]);
    b.op("Squeezed", vec![num(0.3), num(0.5)], &[2]);
    b.op("Dgate", vec![num(0.25), num(-0.7)], &[1]);
    b.op("CXgate", vec![p(0)], &[0, 2]);
    b.op("CZgate", vec![p(1)], &[2, 1]);
    // An input-dependent CZgate (input gradients; rebuilt per evaluation).
    b.op(
        "CZgate",
        vec![Arg::Expr(cvc::exec::build::input(0, 0))],
        &[1, 0],
    );
    b.op("Pgate", vec![p(2)], &[1]);
    let w = interferometer_3x3();
    b.op(
        "Interferometer",
        vec![Arg::Value(Value::Array(cvc::ir::program::Array {
            dtype: cvc::ir::program::ScalarType::Complex,
            shape: vec![3, 3],
            data: w,
        }))],
        &[0, 1, 2],
    );
    b.op("Vgate", vec![p(3)], &[2]);
    b.op("CXgate", vec![p(4)], &[2, 1]);
    b.output(
        "y",
        vec![
            mean(X(0)),
            mean(P(1)),
            mean(N(2)),
            mean(X(2)),
            mean(P(0)),
            mean(Norm),
        ],
    );
    let prog = b.build();
    let params = [0.28, -0.35, 0.4, 0.2, 0.45];
    let x0 = [0.3];
    let mut pure_out: Vec<f64> = Vec::new();
    for mixed in [false, true] {
        let o = CompileOptions {
            mixed,
            ..opts(Operators::Exact, c)
        };
        let mut circ = Circuit::compile(&prog, &o).expect("compile");
        circ.bind_params(&params).expect("bind");
        let n_out = circ.output_len();
        let mut out = vec![0.0; n_out];
        let mut jac = vec![0.0; n_out * params.len()];
        let mut jac_in = vec![0.0; n_out];
        circ.jacobian(&x0, &mut out, &mut jac, Some(&mut jac_in))
            .expect("jacobian");
        if mixed {
            for (a, b) in out.iter().zip(&pure_out) {
                assert!((a - b).abs() < 1e-12, "mixed {a} vs pure {b}");
            }
        } else {
            pure_out = out.clone();
        }
        let h = 1e-5;
        let check = |fd: f64, an: f64, what: &str| {
            assert!(
                (fd - an).abs() < 1e-7 * (1.0 + fd.abs()),
                "mixed {mixed} {what}: fd {fd} vs reverse {an}"
            );
        };
        let mut f = |q: &[f64], x: f64| {
            circ.bind_params(q).expect("bind");
            let mut o = vec![0.0; n_out];
            circ.eval(&[x], &mut o).expect("eval");
            o
        };
        let mut moved = 0;
        for j in 0..params.len() {
            let (mut up, mut dn) = (params.to_vec(), params.to_vec());
            up[j] += h;
            dn[j] -= h;
            let (fu, fl) = (f(&up, x0[0]), f(&dn, x0[0]));
            for i in 0..n_out {
                let fd = (fu[i] - fl[i]) / (2.0 * h);
                moved += usize::from(fd.abs() > 1e-3);
                check(
                    fd,
                    jac[i * params.len() + j],
                    &format!("out {i} wrt th[{j}]"),
                );
            }
        }
        let (fu, fl) = (f(&params, x0[0] + h), f(&params, x0[0] - h));
        for i in 0..n_out {
            let fd = (fu[i] - fl[i]) / (2.0 * h);
            moved += usize::from(fd.abs() > 1e-3);
            check(fd, jac_in[i], &format!("out {i} wrt x"));
        }
        // The derivatives are not trivially zero (every param moves some output).
        assert!(moved > params.len(), "only {moved} nonzero derivatives");
    }
}

/// A fixed 3x3 unitary: `exp(i H)` of [`hermitian_3x3`].
fn interferometer_3x3() -> Vec<C> {
    let ih: Vec<C> = hermitian_3x3()
        .iter()
        .map(|z| C::new(0.0, 1.0) * z)
        .collect();
    expm(3, &ih)
}

/// A fixed Hermitian 3x3 `H`, row-major.
fn hermitian_3x3() -> [C; 9] {
    [
        C::new(0.3, 0.0),
        C::new(0.5, 0.2),
        C::new(-0.1, 0.4),
        C::new(0.5, -0.2),
        C::new(-0.7, 0.0),
        C::new(0.6, 0.1),
        C::new(-0.1, -0.4),
        C::new(0.6, -0.1),
        C::new(0.2, 0.0),
    ]
}

/// `cvc run --operators`: `exact` changes a Vgate circuit's numbers to the exact operator's
/// (those of `Operators::Exact` in the library), `sf` is the default, and `exact` runs a
/// CXgate as the exact operator (the library's number, away from SF's reading).
#[test]
fn run_flag_selects_the_operators() {
    let dir = std::env::temp_dir().join(format!("cvc_exact_ops_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let vfile = dir.join("v.xbb");
    let cxfile = dir.join("cx.xbb");
    std::fs::write(
        &vfile,
        "name v\nversion 1.0\ntarget fock (cutoff_dim=8)\n\nDgate(0.4, 0.1) | 0\nVgate(0.3) | 0\n",
    )
    .expect("write");
    std::fs::write(
        &cxfile,
        "name cx\nversion 1.0\ntarget fock (cutoff_dim=6)\n\nCoherent(0.5) | 0\nCXgate(0.28) | [0, 1]\n",
    )
    .expect("write");
    let run = |file: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["run", file.to_str().expect("path"), "--format", "json"];
        args.extend_from_slice(extra);
        std::process::Command::new(env!("CARGO_BIN_EXE_cvc"))
            .args(&args)
            .output()
            .expect("run cvc")
    };
    let var_p = |out: &std::process::Output| -> f64 {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        j["modes"][0]["var_p"].as_f64().expect("var_p")
    };
    let (default, sf, ex) = (
        var_p(&run(&vfile, &[])),
        var_p(&run(&vfile, &["--operators", "sf"])),
        var_p(&run(&vfile, &["--operators", "exact"])),
    );
    assert_eq!(default, sf);
    // The library's exact reading of the same circuit.
    let mut b = ProgramBuilder::new("v", 1, 8);
    b.op("Dgate", vec![num(0.4), num(0.1)], &[0]);
    b.op("Vgate", vec![num(0.3)], &[0]);
    b.output("y", vec![cvc::exec::build::var(P(0))]);
    let mut c = Circuit::compile(&b.build(), &opts(Operators::Exact, 8)).expect("compile");
    c.bind_params(&[]).expect("bind");
    let mut o = [0.0];
    c.eval(&[], &mut o).expect("eval");
    assert!((ex - o[0]).abs() < 1e-12, "{ex} vs {}", o[0]);
    assert!((ex - sf).abs() > 1e-6, "exact {ex} vs sf {sf}");
    let var_x1 = |out: &std::process::Output| -> f64 {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        j["modes"][1]["var_x"].as_f64().expect("var_x")
    };
    let (cx_sf, cx_ex) = (
        var_x1(&run(&cxfile, &[])),
        var_x1(&run(&cxfile, &["--operators", "exact"])),
    );
    let mut b = ProgramBuilder::new("cx", 2, 6);
    b.op("Coherent", vec![num(0.5)], &[0]);
    b.op("CXgate", vec![num(0.28)], &[0, 1]);
    b.output("y", vec![cvc::exec::build::var(X(1))]);
    let mut c = Circuit::compile(&b.build(), &opts(Operators::Exact, 6)).expect("compile");
    c.bind_params(&[]).expect("bind");
    c.eval(&[], &mut o).expect("eval");
    assert!((cx_ex - o[0]).abs() < 1e-12, "{cx_ex} vs {}", o[0]);
    assert!((cx_ex - cx_sf).abs() > 1e-6, "exact {cx_ex} vs sf {cx_sf}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The train config's `operators` key reaches the run: under `exact` a circuit with a
/// parametrised CXgate trains (derivatives through the exact gate) and its checkpoint records
/// the setting, a bad value is a settings error naming the key, and the default `sf` stays
/// out of `config.toml`.
#[test]
fn train_config_operators_reaches_the_policy() {
    use cvc::rl::config::Config;
    use cvc::rl::train::{self, NoProgress, RunOptions};
    let dir = std::env::temp_dir().join(format!("cvc_exact_train_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("cx.cv");
    let src = cvc::rl::circuit_policy::DEFAULT_CIRCUIT
        .replace("output logits", "CXgate(th[0, 0]) | [0, 1]\noutput logits");
    std::fs::write(&file, src).expect("write");
    let cfg = Config {
        circuit: file.display().to_string(),
        cutoff: 4,
        agents: 1,
        episodes: 1,
        operators: "exact".into(),
        filter: cvc::rl::config::Filter::None,
        ..Config::default()
    };
    cfg.validate().expect("valid");
    train::train(&cfg, &dir.join("run"), &RunOptions::default(), &NoProgress)
        .expect("a parametrised CXgate trains under exact");
    let st = cvc::rl::checkpoint::load(&dir.join("run/agent_000/checkpoint.json")).expect("ckpt");
    assert_eq!(st.config.operators, "exact");
    let bad = Config::from_toml_str("operators = \"exactly\"\n").expect("parses");
    let e = bad.validate().expect_err("bad operators");
    assert!(e.contains("operators") && e.contains("exactly"), "{e}");
    let toml = Config::default().to_toml().expect("toml");
    assert!(!toml.contains("operators"), "{toml}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Distances of `a` (SF's reading) from `b` (the exact operator), both `d x d` row-major:
/// the largest element difference, the Frobenius norm, the spectral norm (power iteration on
/// `D^H D`), the largest column 2-norm (worst Fock input), the vacuum column's largest element
/// and 2-norm, and the trace distance `sqrt(1 - |<a|b>|^2)` of the two output states of the
/// vacuum (each normalised).
fn distances(a: &[C], b: &[C], d: usize) -> [f64; 7] {
    let diff: Vec<C> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let max_el = diff.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let frob = diff.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
    let col = |n: usize| {
        (0..d)
            .map(|m| diff[m * d + n].norm_sqr())
            .sum::<f64>()
            .sqrt()
    };
    let worst_col = (0..d).map(col).fold(0.0, f64::max);
    let vac_el = (0..d).map(|m| diff[m * d].norm()).fold(0.0, f64::max);
    let mut v = vec![C::new(1.0, 0.0); d];
    let mut sigma = 0.0;
    for _ in 0..500 {
        let w: Vec<C> = (0..d)
            .map(|m| (0..d).map(|n| diff[m * d + n] * v[n]).sum())
            .collect();
        let u: Vec<C> = (0..d)
            .map(|n| (0..d).map(|m| diff[m * d + n].conj() * w[m]).sum())
            .collect();
        let norm = u.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
        sigma = norm.sqrt();
        v = u.iter().map(|z| z / norm).collect();
    }
    let (na, nb) = (
        (0..d).map(|m| a[m * d].norm_sqr()).sum::<f64>(),
        (0..d).map(|m| b[m * d].norm_sqr()).sum::<f64>(),
    );
    let overlap: C = (0..d).map(|m| a[m * d].conj() * b[m * d]).sum();
    let trace = (1.0 - overlap.norm_sqr() / (na * nb)).max(0.0).sqrt();
    [max_el, frob, sigma, worst_col, vac_el, col(0), trace]
}

/// How far SF's truncated readings are from the exact operators, by every measure of
/// [`distances`], for CXgate(0.28) at cutoff 6 and the 3x3 interferometer
/// [`interferometer_3x3`] at cutoff 6; printed with `--nocapture`
/// (docs/strawberryfields.md quotes these), and bracketed here so the quoted numbers stay
/// true.
#[test]
fn sf_readings_distance_from_the_exact_operators() {
    let c: usize = 6;
    let (a, b) = exact::cx_map(0.28);
    let mut ex = vec![ZERO; c.pow(4)];
    exact::gaussian_unitary(&a, &b, 2, c, false, &mut ex);
    let sf = executor_matrix("CXgate", vec![num(0.28)], 2, c, Operators::Sf);
    let cx = distances(&sf, &ex, c * c);
    let w = interferometer_3x3();
    let mut ex3 = vec![ZERO; c.pow(6)];
    exact::gaussian_unitary(&w, &[ZERO; 9], 3, c, true, &mut ex3);
    let array = cvc::ir::program::Array {
        dtype: cvc::ir::program::ScalarType::Complex,
        shape: vec![3, 3],
        data: w,
    };
    let sf3 = executor_matrix(
        "Interferometer",
        vec![Arg::Value(Value::Array(array))],
        3,
        c,
        Operators::Sf,
    );
    let bs = distances(&sf3, &ex3, c * c * c);
    let names = [
        "max element",
        "Frobenius",
        "spectral",
        "worst Fock column",
        "vacuum column, max element",
        "vacuum column, 2-norm",
        "vacuum, trace distance",
    ];
    for (i, n) in names.iter().enumerate() {
        println!(
            "{n:>28}: CXgate(0.28) {:.3e}   3x3 interferometer {:.3e}   (cutoff 6)",
            cx[i], bs[i]
        );
    }
    // The readings differ, more for CX (squeezers truncated in between) than for the mesh.
    assert!(cx.iter().all(|&x| x > 1e-4), "{cx:?}");
    assert!(bs[0] > 1e-8 && bs[0] < cx[0], "{bs:?}");
}
