"""`cvc.Circuit`: declarations, values and Jacobians against the `cvc` command line and finite
differences, batches equal to loops of single calls bit for bit, states, shots, bad input."""

import numpy as np
import pytest

import cvc

S = [0.05, -0.3]


@pytest.fixture(scope="module")
def single(circuits):
    return cvc.Circuit.load(circuits / "cartpole_single.cv")


@pytest.fixture(scope="module")
def reupload(circuits):
    return cvc.Circuit.load(circuits / "cartpole_reupload.cv")


def test_declarations(single):
    assert (single.modes, single.cutoff, single.mixed) == (2, 16, False)
    assert [(t.name, t.shape, t.offset, t.size) for t in single.inputs] == [("s", (2,), 0, 2)]
    assert [(t.name, t.shape) for t in single.outputs] == [("logits", (2,))]
    (th,) = single.params
    assert (th.name, th.shape, th.size, th.init, th.init_args) == ("th", (3, 14), 42, "normal", (0.0, 0.1))
    assert single.param_names[:2] == ["th[0]", "th[1]"] and len(single.param_names) == 42
    assert single.active_mask.shape == (42,) and single.active_mask.any()


def test_cutoff_override(circuits):
    c = cvc.Circuit.load(circuits / "cartpole_single.cv", cutoff=6)
    assert c.cutoff == 6 and c.state(S).shape == (6, 6)


def test_run_equals_command_line(cli, single, circuits):
    f = circuits / "cartpole_single.cv"
    for seed in (0, 3):
        ref = cli("run", f, "--input", "s=0.05,-0.3", "--init-seed", seed, "--format", "json", json_out=True)
        got = single.run({"s": S}, single.init_params(seed), stats=True)
        assert got["logits"].tolist() == ref["outputs"]["logits"]
        for k in ("x", "p", "n", "var_x", "var_p"):
            assert got["mode." + k].tolist() == [m[k] for m in ref["modes"]]
        assert float(got["state.norm"]) == ref["norm"]
    # params=None is the command line's default (--init-seed 0)
    assert np.array_equal(single.run(S)["logits"], single.run(S, single.init_params(0))["logits"])


def test_grad_equals_command_line(cli, reupload, circuits):
    f = circuits / "cartpole_reupload.cv"
    ref = cli("grad", f, "--input", "s=0.05,-0.3", "--init-seed", 2, "--format", "json", json_out=True)
    g = reupload.grad({"s": S}, reupload.init_params(2))
    assert g["outputs"]["logits"].tolist() == ref["outputs"]["logits"]
    for out, per in ref["jacobian"].items():
        for name, rows in per.items():
            p = next(p for p in reupload.params if p.name == name)
            got = g["jacobian"][out][name].reshape(len(rows), p.size)
            assert got.tolist() == rows


def test_params_json_equals_command_line(cli, single, circuits, tmp_path):
    theta = np.linspace(-0.2, 0.3, 42)
    pf = tmp_path / "p.json"
    pf.write_text('{"th": [%s]}' % ", ".join(repr(float(v)) for v in theta))
    ref = cli("grad", circuits / "cartpole_single.cv", "--input", "s=0.1,0.2", "--params", pf, "--format", "json", json_out=True)
    p = single.params_from_json(pf)
    assert p.tolist() == theta.tolist()
    g = single.grad([0.1, 0.2], {"th": theta.reshape(3, 14)})
    assert g["outputs"]["logits"].tolist() == ref["outputs"]["logits"]
    assert g["jacobian"]["logits"]["th"].reshape(2, 42).tolist() == ref["jacobian"]["logits"]["th"]


def test_jacobian_against_finite_differences(single):
    p = single.init_params(1)
    x = np.array([0.4, -0.7])
    g = single.grad(x, p, wrt_inputs=True)
    h = 1e-6
    fd = np.empty((2, 42))
    for j in range(42):
        e = np.zeros(42)
        e[j] = h
        fd[:, j] = (single.forward(x, p + e) - single.forward(x, p - e)) / (2 * h)
    np.testing.assert_allclose(g["flat"], fd, rtol=1e-6, atol=1e-8)
    fdi = np.stack([(single.forward(x + h * e, p) - single.forward(x - h * e, p)) / (2 * h) for e in np.eye(2)], axis=1)
    np.testing.assert_allclose(g["flat_inputs"], fdi, rtol=1e-6, atol=1e-8)


def test_batch_is_a_loop_of_singles_bit_for_bit(reupload):
    rng = np.random.default_rng(7)
    xs = rng.normal(size=(4, 3, 2))
    p = reupload.init_params(5)
    cot = rng.normal(size=(4, 3, 2))
    out = reupload.run(xs, p, stats=True)
    g = reupload.grad(xs, p, wrt_inputs=True)
    v = reupload.vjp(xs, p, cot)
    st = reupload.state(xs, p)
    assert out["logits"].shape == (4, 3, 2) and g["flat"].shape == (4, 3, 2, 42)
    gp = np.zeros(42)
    for i in range(4):
        for j in range(3):
            one = reupload.run(xs[i, j], p, stats=True)
            for k in out:
                assert np.array_equal(out[k][i, j], one[k])
            gi = reupload.grad(xs[i, j], p, wrt_inputs=True)
            assert np.array_equal(g["flat"][i, j], gi["flat"])
            assert np.array_equal(g["flat_inputs"][i, j], gi["flat_inputs"])
            vi = reupload.vjp(xs[i, j], p, cot[i, j])
            assert np.array_equal(v["inputs"][i, j], vi["inputs"])
            assert np.array_equal(v["outputs"][i, j], vi["outputs"])
            gp += vi["params"]
            assert np.array_equal(st[i, j], reupload.state(xs[i, j], p))
    np.testing.assert_allclose(v["params"], gp, rtol=1e-12, atol=1e-14)


def test_vjp_is_the_jacobian_contracted(single):
    p = single.init_params(3)
    x = np.array([0.3, 0.1])
    g = single.grad(x, p, wrt_inputs=True)
    for i in range(2):
        e = np.eye(2)[i]
        v = single.vjp(x, p, e)
        # a one-hot cotangent runs the same reverse pass as the Jacobian's row i
        assert np.array_equal(v["params"], g["flat"][i])
        assert np.array_equal(v["inputs"], g["flat_inputs"][i])
    c = np.array([0.7, -1.3])
    v = single.vjp(x, p, {"logits": c})
    np.testing.assert_allclose(v["params"], c @ g["flat"], rtol=1e-12, atol=1e-14)


def test_state_agrees_with_mode_statistics(single):
    psi = single.state(S)
    r = single.run(S, stats=True)
    assert psi.dtype == np.complex128
    np.testing.assert_allclose(np.sum(np.abs(psi) ** 2), r["state.norm"], rtol=1e-12)
    n = np.arange(single.cutoff)
    prob = np.abs(psi) ** 2
    np.testing.assert_allclose([prob.sum(1) @ n, prob.sum(0) @ n], r["mode.n"], rtol=1e-10)


def test_density_matrix(circuits):
    # Trailing loss is a map on the pure state's moments; mixed=True keeps a density matrix.
    assert not cvc.Circuit.load(circuits / "lossy_beamsplitter.cv").mixed
    c = cvc.Circuit.load(circuits / "lossy_beamsplitter.cv", mixed=True)
    assert c.mixed and c.input_size == 0
    rho = c.state()
    d = c.cutoff**2
    m = rho.reshape(d, d)
    np.testing.assert_allclose(m, m.conj().T, atol=1e-12)
    r = c.run()
    np.testing.assert_allclose(np.trace(m).real, r["trace"], rtol=1e-12)
    # the header's closed form: var = 0.8 cosh(0.8) + 0.2 on each arm
    np.testing.assert_allclose(r["var_x"], [0.8 * np.cosh(0.8) + 0.2] * 2, rtol=1e-4)


def test_shots_equal_command_line(cli, single, circuits):
    ref = cli("run", circuits / "cartpole_single.cv", "--input", "s=0.05,-0.3", "--shots", 500, "--shot-seed", 4, "--format", "json", json_out=True)
    got = single.run(S, shots=500, shot_seed=4, stats=True)
    assert got["logits"].tolist() == ref["outputs"]["logits"]
    assert got["mode.x"].tolist() == [m["x"] for m in ref["modes"]]
    assert float(got["state.norm"]) == ref["norm"]
    batch = single.run([S, S], shots=500, shot_seed=4)["logits"]
    assert batch[0].tolist() == ref["outputs"]["logits"] and not np.array_equal(batch[0], batch[1])


XBB = """name free
version 1.0
target fock (cutoff_dim=8)

Dgate({alpha}, 0.0) | 0
Sgate(0.2, 0.0) | 0
"""


def test_free_parameters(cli, tmp_path):
    f = tmp_path / "free.xbb"
    f.write_text(XBB)
    c = cvc.Circuit.load(f)
    assert c.free_names == ["alpha"]
    with pytest.raises(cvc.CircuitError, match="alpha"):
        c.run()
    c.bind(alpha=0.3)
    ref = cli("run", f, "--bind", "alpha=0.3", "--format", "json", json_out=True)
    r = c.run(stats=True)
    assert r["mode.x"].tolist() == [m["x"] for m in ref["modes"]]
    assert cvc.Circuit.load(f, bind={"alpha": 0.3}).run(stats=True)["mode.x"].tolist() == r["mode.x"].tolist()


BAD = """name bad
version 1.0
target fock (cutoff_dim=4)

Dgat(0.5) | 0
Dgate("0.3") | 0
"""


def test_errors_carry_structured_diagnostics(cli, tmp_path):
    f = tmp_path / "bad.cv"
    f.write_text(BAD)
    with pytest.raises(cvc.CheckError) as ei:
        cvc.Circuit.load(f)
    e = ei.value
    (err,) = e.errors
    assert (err.code, err.severity, err.line, err.column, err.end_column) == ("E0229", "error", 5, 1, 5)
    assert "did you mean `Dgate`" in (err.help or "")
    assert any(d.code == "W0001" and d.severity == "warning" and d.line == 6 for d in e.diagnostics)
    # the rendered report is the one `cvc check` prints
    assert "[E0229] Error: unknown operation `Dgat`" in e.report and str(e) == e.report
    ref = [__import__("json").loads(line) for line in cli_lines(cli, f)]
    assert [(d["code"], d["line"], d["column"]) for d in ref] == [(d.code, d.line, d.column) for d in e.diagnostics]


def cli_lines(cli, f):
    import subprocess

    from conftest import cli_path

    out = subprocess.run([cli_path(), "check", str(f), "--format", "json"], capture_output=True, text=True)
    assert out.returncode == 1
    return [line for line in out.stdout.splitlines() if line.strip()]


def test_warnings_on_a_clean_circuit():
    c = cvc.Circuit.from_source("target fock (cutoff_dim=4)\nDgate(0.1) | 0\n", name="nohead.cv")
    assert [d.code for d in c.warnings] == ["W0010"] and c.warnings[0].line == 1


def test_unreadable_file(tmp_path):
    with pytest.raises(cvc.CheckError) as ei:
        cvc.Circuit.load(tmp_path / "missing.cv")
    assert ei.value.diagnostics[0].code == "E0001" and ei.value.diagnostics[0].line is None


def test_bad_arrays_and_options(single, circuits):
    with pytest.raises(cvc.CircuitError, match="inputs"):
        single.run([1.0, 2.0, 3.0])
    with pytest.raises(cvc.CircuitError, match="params"):
        single.run(S, np.zeros(41))
    with pytest.raises(cvc.CircuitError, match="no such name"):
        single.run({"x": S})
    with pytest.raises(ValueError, match="dialect"):
        cvc.Circuit.from_source("", dialect="qasm")
    with pytest.raises(cvc.CircuitError, match="limit"):
        cvc.Circuit.load(circuits / "cartpole_single.cv", max_bytes=1000)
    with pytest.raises(cvc.CircuitError, match="cutoff"):
        cvc.Circuit.from_source("name n\nversion 1.0\nDgate(0.1) | 0\n")


def test_an_input_outside_a_gates_domain_is_refused_in_checks_words():
    src = "name rt\nversion 1.0\ntarget fock (cutoff_dim=5)\ninput x\nSgate(0.3) | 0\nKgate(0.2) | 0\nLossChannel({}) | 0\nKgate(0.2) | 0\noutput n = mean(N(0))\n"
    c = cvc.Circuit.from_source(src.format("x"), name="rt.cv")
    with pytest.raises(cvc.CircuitError, match=r"LossChannel: `T` must be in \[0, 1\], got 2"):
        c.run([2.0])
    # Inside the domain the input gives what the same constant gives (to rounding: a constant
    # loss runs on its own real kernel).
    constant = cvc.Circuit.from_source(src.format("0.25").replace("input x\n", ""), name="rc.cv")
    assert c.run([0.25])["n"].item() == pytest.approx(constant.run()["n"].item(), rel=1e-13)


def test_dialect_xbb_from_source():
    c = cvc.Circuit.from_source(XBB, dialect="xbb", bind={"alpha": 0.5})
    assert c.free_names == ["alpha"] and c.state().shape == (8,)
