"""`operators="exact"` from Python: a circuit with a parametrised CXgate loaded with the exact
operators equals `cvc run` / `cvc grad --operators exact` bit for bit, differs from SF's reading,
and carries its operators into `cvc.train`; an unknown reading is refused by name."""

import numpy as np
import pytest

import cvc

SOURCE = """name cx_exact
version 1.0
target fock (cutoff_dim=6)

input x[1]
param t[1] ~ const(0.28)

Dgate(x[0], 0) | 0
Dgate(0.3, 0) | 1
CXgate(t[0]) | [0, 1]

output y = mean(X(1))
"""


@pytest.fixture()
def cx_file(tmp_path):
    p = tmp_path / "cx_exact.cv"
    p.write_text(SOURCE)
    return p


def test_exact_operators_equal_the_command_line(cli, cx_file):
    exact = cvc.Circuit.load(cx_file, operators="exact")
    sf = cvc.Circuit.load(cx_file)
    assert exact.operators == "exact" and sf.operators == "sf"
    p = exact.init_params(0)
    ref = cli("run", cx_file, "--operators", "exact", "--input", "x=0.4", "--format", "json", json_out=True)
    got = exact.run({"x": [0.4]}, p)["y"]
    assert np.ravel(got).tolist() == ref["outputs"]["y"]
    # SF's decomposition truncated in between reads another number at cutoff 6
    assert not np.allclose(sf.run({"x": [0.4]}, p)["y"], got, rtol=1e-9, atol=0)
    gref = cli("grad", cx_file, "--operators", "exact", "--input", "x=0.4", "--format", "json", json_out=True)
    g = exact.grad([0.4], p)
    assert g["jacobian"]["y"]["t"].reshape(-1).tolist() == np.ravel(gref["jacobian"]["y"]["t"]).tolist()


def test_an_unknown_reading_is_refused_by_name(cx_file):
    with pytest.raises(ValueError, match="operators"):
        cvc.Circuit.load(cx_file, operators="approximate")


def test_a_circuit_brings_its_operators_into_training(circuits, tmp_path):
    c = cvc.Circuit.load(circuits / "cartpole_single.cv", operators="exact")
    run = tmp_path / "run"
    cvc.train(c, agents=1, episodes=2, seed=1, out=run)
    assert 'operators = "exact"' in (run / "config.toml").read_text()
    plain = tmp_path / "plain"
    cvc.train(cvc.Circuit.load(circuits / "cartpole_single.cv"), agents=1, episodes=2, seed=1, out=plain)
    assert "operators" not in (plain / "config.toml").read_text()
