"""`cvc.train` is `cvc train`: the same run directory and episodes for the same settings;
Ctrl-C or a raising callback stops cleanly and the run resumes to the uninterrupted results;
`load_run` and `Policy` read the run back."""

import os
import signal
import threading

import numpy as np
import pytest

import cvc

SMALL = dict(agents=2, episodes=6, seed=5, checkpoint_every=50)


def rows(run, agent=0):
    """Columns 1-10 of an agent's episodes.csv (the last two are timings)."""
    lines = (run / f"agent_{agent:03d}" / "episodes.csv").read_text().splitlines()
    return [",".join(line.split(",")[:10]) for line in lines]


def cli_train(cli, out, *extra):
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in SMALL.items()]
    cli("train", *extra, *flags, "--out", out, "--no-progress", "--jobs", 1)


@pytest.fixture(scope="module")
def reference(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    cli_train(cli, out)
    return out


def test_equals_command_line(reference, tmp_path):
    events = []
    summary = cvc.train(out=tmp_path / "run", progress=events.append, **SMALL)
    run = tmp_path / "run"
    for a in range(2):
        assert rows(run, a) == rows(reference, a)
    assert (run / "config.toml").read_text() == (reference / "config.toml").read_text()
    assert (run / "circuit.cv").read_text() == (reference / "circuit.cv").read_text()
    assert summary["agents"] == 2 and len(summary["agents_summary"]) == 2
    eps = [e for e in events if e.kind == "episode"]
    assert sorted((e.agent, e.episode) for e in eps) == [(a, k) for a in range(2) for k in range(1, 7)]
    assert {e.kind for e in events} == {"start", "episode", "finish"}


def test_circuit_object_and_mlp(cli, circuits, tmp_path):
    c = cvc.Circuit.load(circuits / "cartpole_single.cv", cutoff=8)
    cvc.train(c, out=tmp_path / "py", agents=1, episodes=3, seed=2)
    cli("train", circuits / "cartpole_single.cv", "--cutoff", 8, "--agents", 1, "--episodes", 3, "--seed", 2, "--out", tmp_path / "cli", "--no-progress")
    assert rows(tmp_path / "py") == rows(tmp_path / "cli")
    cvc.train(policy="mlp:8", env="CartPole-v0", out=tmp_path / "mlp", agents=1, episodes=3, seed=2)
    cli("train", "--policy", "mlp:8", "--env", "CartPole-v0", "--agents", 1, "--episodes", 3, "--seed", 2, "--out", tmp_path / "mlp-cli", "--no-progress")
    assert rows(tmp_path / "mlp") == rows(tmp_path / "mlp-cli")


def test_callback_interrupt_then_resume(reference, tmp_path):
    run = tmp_path / "run"

    def stop(e):
        if e.kind == "episode" and e.agent == 0 and e.episode == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cvc.train(out=run, progress=stop, jobs=1, **SMALL)
    partial = cvc.load_run(run)
    assert partial.summary is None
    assert len(partial.episodes[0]["return"]) < 6
    cvc.train(resume=run)
    for a in range(2):
        assert rows(run, a) == rows(reference, a)


def test_sigint_stops_cleanly(cli, tmp_path):
    run = tmp_path / "run"
    seen = threading.Event()

    def progress(e):
        if e.kind == "episode" and not seen.is_set():
            seen.set()
            # a real Ctrl-C, delivered while the trainer works
            threading.Timer(0.0, os.kill, (os.getpid(), signal.SIGINT)).start()

    with pytest.raises(KeyboardInterrupt):
        cvc.train(out=run, progress=progress, jobs=1, **dict(SMALL, episodes=400))
    done = [len(e["return"]) for e in cvc.load_run(run).episodes]
    assert max(done) < 400
    # continue to a length at least what was done, and compare with one uninterrupted run
    target = max(done + [6])
    cvc.train(resume=run, episodes=target)
    ref = tmp_path / "ref"
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in dict(SMALL, episodes=target).items()]
    cli("train", *flags, "--out", ref, "--no-progress")
    for a in range(2):
        assert rows(run, a) == rows(ref, a)


def test_killed_run_resumes(reference, tmp_path):
    run = tmp_path / "run"
    with pytest.raises(cvc.TrainError, match="interrupted after episode 3"):
        cvc.train(out=run, _interrupt_after=3, **SMALL)
    cvc.train(resume=run)
    for a in range(2):
        assert rows(run, a) == rows(reference, a)


def test_load_run_and_policy(cli, reference):
    r = cvc.load_run(reference)
    assert r.config["seed"] == 5 and r.summary["episodes"] == 6
    assert r.returns.shape == (2, 6) and r.returns.dtype == np.float64
    e = r.episodes[1]
    assert e["episode"].tolist() == list(range(1, 7)) and e["length"].dtype == np.int64
    np.testing.assert_array_equal(e["return"], e["length"].astype(float))
    assert np.isfinite(e["policy_loss"]).all()
    p = cvc.Policy.load(r.checkpoint(1))
    assert (p.obs_dim, p.output_len, p.action_len, p.discrete, p.episode) == (2, 2, 1, True, 6)
    obs = np.array([[0.01, 0.2], [-0.05, -0.4]])
    probs = p.probs(obs)
    np.testing.assert_allclose(probs.sum(-1), 1.0)
    assert p.act(obs, greedy=True).tolist() == probs.argmax(-1).tolist()
    assert isinstance(p.act(obs[0]), int)
    out = cli("eval", r.checkpoint(1), "--episodes", 3, "--greedy", "--seed", 9)
    ref = [float(line.split()[-1]) for line in out.splitlines() if line.startswith("episode")]
    assert p.evaluate(3, greedy=True, seed=9).tolist() == ref


def test_bad_settings(tmp_path):
    with pytest.raises(cvc.TrainError, match="unknown field"):
        cvc.train(out=tmp_path / "a", agents=1, episodes=1, no_such_key=3)
    with pytest.raises(cvc.TrainError, match=r"agents must be in 1\.\.="):
        cvc.train(out=tmp_path / "b", agents=0)
    cvc.train(out=tmp_path / "c", agents=1, episodes=1)
    with pytest.raises(cvc.TrainError, match="already holds a training run"):
        cvc.train(out=tmp_path / "c", agents=1, episodes=1)
    assert cvc.default_config()["episodes"] == 1000
