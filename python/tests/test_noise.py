"""The noise model from Python: `cvc.Circuit` loaded with loss, detector efficiency and a
thermal bath equals `cvc run` / `cvc grad` with the same flags bit for bit and obeys the loss
channel's closed forms; `cvc.train(loss=...)` equals `cvc train --loss ...`; bad settings
raise with the setting's name."""

import numpy as np
import pytest

import cvc

S = [0.05, -0.3]
NOISE = dict(loss=0.1, loss_per="gate", detector_efficiency=0.9, thermal_n=0.2)
FLAGS = ["--loss", 0.1, "--loss-per", "gate", "--detector-efficiency", 0.9, "--thermal-n", 0.2]


@pytest.fixture(scope="module")
def noisy(circuits):
    return cvc.Circuit.load(circuits / "cartpole_single.cv", cutoff=6, **NOISE)


def test_run_and_grad_equal_command_line(cli, noisy, circuits):
    f = circuits / "cartpole_single.cv"
    assert noisy.mixed and noisy.noise == NOISE
    ref = cli("run", f, "--cutoff", 6, *FLAGS, "--input", "s=0.05,-0.3", "--init-seed", 1, "--format", "json", json_out=True)
    got = noisy.run({"s": S}, noisy.init_params(1), stats=True)
    assert got["logits"].tolist() == ref["outputs"]["logits"]
    assert got["mode.n"].tolist() == [m["n"] for m in ref["modes"]]
    assert float(got["state.norm"]) == ref["norm"]
    # the channels change the numbers: the noiseless circuit gives others
    clean = cvc.Circuit.load(f, cutoff=6).run({"s": S}, noisy.init_params(1))["logits"]
    assert not np.allclose(clean, got["logits"], rtol=1e-6)
    gref = cli("grad", f, "--cutoff", 6, *FLAGS, "--input", "s=0.05,-0.3", "--init-seed", 1, "--format", "json", json_out=True)
    g = noisy.grad(S, noisy.init_params(1))
    assert g["jacobian"]["logits"]["th"].reshape(2, 42).tolist() == gref["jacobian"]["logits"]["th"]


def test_vjp_and_state_of_a_noisy_circuit(noisy):
    p = noisy.init_params(2)
    x = np.array([[0.05, -0.3], [0.4, 0.1]])
    cot = np.array([[1.0, -0.5], [0.25, 2.0]])
    jac = noisy.grad(x, p)["flat"]
    v = noisy.vjp(x, p, cot)
    np.testing.assert_allclose(v["params"], np.einsum("bo,bop->p", cot, jac), rtol=1e-10, atol=1e-13)
    # a density matrix: Hermitian, trace = the norm the run reports
    rho = noisy.state(x[0], p)
    d = noisy.cutoff**2
    m = rho.reshape(d, d)
    np.testing.assert_allclose(m, m.conj().T, atol=1e-12)
    np.testing.assert_allclose(np.trace(m).real, noisy.run(x[0], p, stats=True)["state.norm"], rtol=1e-12)


COHERENT = """name coherent
version 1.0
target fock (cutoff_dim=24)

Dgate(0.8, 0.3) | 0

output x = mean(X(0))
output n = mean(N(0))
"""


def test_loss_closed_forms():
    # A pure-loss channel of transmissivity T on a coherent state: <x> -> sqrt(T) <x> and
    # <n> -> T <n>; into a thermal bath of mean n_th, <n> -> T <n> + (1 - T) n_th.
    clean = cvc.Circuit.from_source(COHERENT).run()
    eta = 0.64
    det = cvc.Circuit.from_source(COHERENT, detector_efficiency=eta).run()
    np.testing.assert_allclose(det["x"], np.sqrt(eta) * clean["x"], rtol=1e-9)
    np.testing.assert_allclose(det["n"], eta * clean["n"], rtol=1e-9)
    # One layer (the circuit has no loop or def): one channel per mode at its end.
    th = cvc.Circuit.from_source(COHERENT, loss=0.3, thermal_n=0.5).run()
    np.testing.assert_allclose(th["n"], 0.7 * clean["n"] + 0.3 * 0.5, rtol=1e-9)
    np.testing.assert_allclose(th["x"], np.sqrt(0.7) * clean["x"], rtol=1e-9)
    # thermal_n alone inserts nothing (no loss to carry the bath in), as on the command line
    assert cvc.Circuit.from_source(COHERENT, thermal_n=0.5).run()["n"] == clean["n"]


def test_bad_noise_settings():
    with pytest.raises(cvc.CircuitError, match="loss = 1.5 is out of range"):
        cvc.Circuit.from_source(COHERENT, loss=1.5)
    with pytest.raises(cvc.CircuitError, match="detector_efficiency"):
        cvc.Circuit.from_source(COHERENT, detector_efficiency=-0.1)
    with pytest.raises(cvc.CircuitError, match="thermal_n"):
        cvc.Circuit.from_source(COHERENT, loss=0.1, thermal_n=float("nan"))
    with pytest.raises(cvc.CircuitError, match='expected "gate" or "layer"'):
        cvc.Circuit.from_source(COHERENT, loss=0.1, loss_per="mode")


def rows(run, agent=0):
    lines = (run / f"agent_{agent:03d}" / "episodes.csv").read_text().splitlines()
    return [",".join(line.split(",")[:10]) for line in lines]


def test_train_noise_equals_command_line(cli, circuits, tmp_path):
    f = circuits / "cartpole_single.cv"
    common = ["--cutoff", 6, "--agents", 1, "--episodes", 3, "--seed", 4, "--no-progress"]
    cli("train", f, *common, "--loss", 0.05, "--loss-per", "gate", "--detector-efficiency", 0.95, "--out", tmp_path / "cli")
    cvc.train(f, out=tmp_path / "py", cutoff=6, agents=1, episodes=3, seed=4, loss=0.05, loss_per="gate", detector_efficiency=0.95)
    assert rows(tmp_path / "py") == rows(tmp_path / "cli")
    assert (tmp_path / "py" / "config.toml").read_text() == (tmp_path / "cli" / "config.toml").read_text()
    # a Circuit loaded with noise brings its settings to the trainer
    c = cvc.Circuit.load(f, cutoff=6, loss=0.05, loss_per="gate", detector_efficiency=0.95)
    cvc.train(c, out=tmp_path / "obj", agents=1, episodes=3, seed=4)
    assert rows(tmp_path / "obj") == rows(tmp_path / "cli")
    assert cvc.load_run(tmp_path / "obj").config["noise"]["loss_per"] == "gate"
    with pytest.raises(cvc.TrainError, match="loss"):
        cvc.train(f, out=tmp_path / "bad", agents=1, episodes=1, loss=2.0)
