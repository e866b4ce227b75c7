"""`cvc.train` is `cvc train`: the same run directory and episodes for the same settings;
Ctrl-C or a raising callback stops cleanly and the run resumes to the uninterrupted results;
`load_run` and `Policy` read the run back."""

import io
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


def test_default_label_names_the_environment(cli, tmp_path, monkeypatch):
    # As `cvc train`: runs/<label> with the environment's label, written into config.toml.
    (tmp_path / "py").mkdir()
    (tmp_path / "cli").mkdir()
    monkeypatch.chdir(tmp_path / "py")
    args = dict(policy="mlp:8", env="Pendulum-v1", agents=1, episodes=2, seed=3)
    s = cvc.train(**args)
    assert s["label"] == "pendulum-v1"
    cli("train", "--policy", "mlp:8", "--env", "Pendulum-v1", "--agents", 1, "--episodes", 2, "--seed", 3, "--no-progress", cwd=tmp_path / "cli")
    py_run, cli_run = tmp_path / "py" / "runs" / "pendulum-v1", tmp_path / "cli" / "runs" / "pendulum-v1"
    assert (py_run / "config.toml").read_text() == (cli_run / "config.toml").read_text()
    assert rows(py_run) == rows(cli_run)
    # a second run goes beside it, as the command line's does
    cvc.train(**args)
    assert (tmp_path / "py" / "runs" / "pendulum-v1-2" / "summary.json").exists()
    # CartPole keeps the paper's label; an explicit label wins
    assert cvc.train(out=tmp_path / "cp", agents=1, episodes=1)["label"] == "cartpole"
    assert cvc.train(out=tmp_path / "named", label="mine", agents=1, episodes=1, **{"env": "Acrobot-v1", "policy": "mlp:4"})["label"] == "mine"


class FakeBar:
    """The tqdm interface ProgressBars uses, recording what it is told."""

    made = []

    def __init__(self, total, initial, desc, position, leave, **kw):
        self.total, self.n, self.desc, self.position, self.kw = total, initial, desc, position, kw
        self.postfix, self.closed = None, False
        FakeBar.made.append(self)

    def update(self, n):
        self.n += n

    def set_postfix_str(self, s, refresh=True):
        self.postfix = s

    def close(self):
        self.closed = True


def test_progress_bars(tmp_path):
    FakeBar.made = []
    bars = cvc.ProgressBars(bar=FakeBar, ncols=60)
    s = cvc.train(out=tmp_path / "run", progress=bars, **SMALL)
    assert sorted(b.position for b in FakeBar.made) == [0, 1]
    for b in FakeBar.made:
        assert (b.total, b.n, b.closed, b.kw) == (6, 6, True, {"ncols": 60})
        ma = s["agents_summary"][b.position]["final_ma20"]
        assert b.postfix == f"MA20 {ma:.1f}"
    # on resume, a bar starts at the episodes already done
    run = tmp_path / "cut"
    with pytest.raises(cvc.TrainError):
        cvc.train(out=run, _interrupt_after=3, **SMALL)
    FakeBar.made = []
    cvc.train(resume=run, progress=cvc.ProgressBars(bar=FakeBar))
    assert [(b.n, b.total) for b in FakeBar.made] == [(6, 6), (6, 6)]
    assert all(b.closed for b in FakeBar.made)
    with pytest.raises(ValueError, match="progress='bars'"):
        cvc.train(out=tmp_path / "x", progress="bars", agents=1, episodes=1)


def test_progress_with_tqdm(tmp_path):
    tqdm = pytest.importorskip("tqdm", reason="tqdm is not installed (pip install tqdm)")
    out = io.StringIO()
    bars = cvc.ProgressBars(bar=tqdm.tqdm, file=out)
    cvc.train(out=tmp_path / "run", progress=bars, **SMALL)
    assert sorted(bars.bars) == [0, 1] and all(b.n == 6 for b in bars.bars.values())
    assert "agent 1" in out.getvalue() and "6/6" in out.getvalue()
