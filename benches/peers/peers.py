#!/usr/bin/env python3
"""Times Strawberry Fields 0.23 on the paper's CartPole policy circuits (cutoff 16).

The circuits are the ones in circuits/cartpole_single.cv and circuits/cartpole_reupload.cv:
two modes; Sgate(0.5, 0) on each; Dgate(x_k, pi/2) on mode k (once, or before every layer);
three layers of BSgate, Dgate(r, 0) x2, Rgate x2, BSgate, Sgate(r, 0) x2, Rgate x2, Kgate x2
(42 trainable parameters, th[l, 0..13] per layer in that order); logits = (<P_0>, <P_1>) / tau.

Measured, each as median / 10th / 90th percentile of wall time over repeated runs and the
median of this process's CPU time, in microseconds:
  fock_forward_us       numpy Fock backend: build the program with this step's numbers, run
                        it, read both <P_k> (what one environment step of a rollout costs)
  fock_forward_templated_us   the same with one program of 44 free parameters bound per step
                        through `args` (SF's templating; slower: sympy binding)
  fock_backend_only_us  the same gates called directly on the Fock backend object: SF's
                        simulation cost without the Program/Engine layer
  tf_forward_us         TensorFlow backend, the same forward pass
  tf_grad_us            TF forward + tf.GradientTape gradient of log pi(a | s) (a scalar,
                        what one PPO sample needs) w.r.t. all 42 parameters
  tf_jacobian_us        TF forward + the 2 x 42 Jacobian of both logits (two reverse passes)
  tf_batch_grad_us      a minibatch of B inputs (TF backend `batch_size=B`) forward + gradient of
                        the summed log-probabilities w.r.t. the 42 shared parameters
Parameters ~ normal(0, 0.1) and inputs s ~ normal(0, 1), from a seeded numpy Generator.
Prints one JSON object (and writes it to --out if given).

Usage: python peers.py [--repeats N] [--threads T] [--out FILE]
"""

import argparse
import json
import os
import platform
import sys
import time


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cutoff", type=int, default=16)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=20, help="timed runs per measurement")
    ap.add_argument("--batch-repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1, help="numpy/TF threads (1: one core)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--tau", type=float, default=1.0)
    ap.add_argument("--no-tf", action="store_true", help="skip the TensorFlow backend")
    ap.add_argument(
        "--tf-dtype",
        choices=("complex64", "complex128"),
        default="complex64",
        help="TF backend precision (complex64 is SF's default)",
    )
    ap.add_argument(
        "--tf-templated",
        action="store_true",
        help="TF: one program with free parameters bound through args (default: a fresh "
        "program per call whose arguments are the tensors)",
    )
    ap.add_argument("--out", help="also write the JSON here")
    return ap.parse_args()


ARGS = parse_args()
# Thread counts must be fixed before numpy / TensorFlow load their thread pools.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[var] = str(ARGS.threads)
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

import numpy as np  # noqa: E402
import strawberryfields as sf  # noqa: E402
from strawberryfields import ops  # noqa: E402
from timing import encode, stats, timed  # noqa: E402

LAYERS = 3
PER_LAYER = 14
NPARAMS = LAYERS * PER_LAYER
HALF_PI = np.pi / 2


def build_program(reupload, theta=None, x=None):
    """The policy circuit: with numbers when `theta` and `x` are given, else with free
    parameters th_i (i < 42) and x_0, x_1 bound at run time."""
    prog = sf.Program(2)
    if theta is None:
        theta = [prog.params(f"th_{i}") for i in range(NPARAMS)]
        x = [prog.params("x_0"), prog.params("x_1")]
    with prog.context as q:
        ops.Sgate(0.5, 0) | q[0]
        ops.Sgate(0.5, 0) | q[1]
        for layer in range(LAYERS):
            if reupload or layer == 0:
                ops.Dgate(x[0], HALF_PI) | q[0]
                ops.Dgate(x[1], HALF_PI) | q[1]
            t = theta[layer * PER_LAYER : (layer + 1) * PER_LAYER]
            ops.BSgate(t[0], t[1]) | (q[0], q[1])
            ops.Dgate(t[2], 0) | q[0]
            ops.Dgate(t[3], 0) | q[1]
            ops.Rgate(t[4]) | q[0]
            ops.Rgate(t[5]) | q[1]
            ops.BSgate(t[6], t[7]) | (q[0], q[1])
            ops.Sgate(t[8], 0) | q[0]
            ops.Sgate(t[9], 0) | q[1]
            ops.Rgate(t[10]) | q[0]
            ops.Rgate(t[11]) | q[1]
            ops.Kgate(t[12]) | q[0]
            ops.Kgate(t[13]) | q[1]
    return prog


def run_on_backend(backend, reupload, theta, x):
    """The same circuit as direct calls on an SF Fock backend object: SF's simulation cost
    without the Program/Engine layer (compilation, parameter binding)."""
    b = backend
    b.reset(cutoff_dim=ARGS.cutoff)
    b.squeeze(0.5, 0, 0)
    b.squeeze(0.5, 0, 1)
    for layer in range(LAYERS):
        if reupload or layer == 0:
            b.displacement(x[0], HALF_PI, 0)
            b.displacement(x[1], HALF_PI, 1)
        t = theta[layer * PER_LAYER : (layer + 1) * PER_LAYER]
        b.beamsplitter(t[0], t[1], 0, 1)
        b.displacement(t[2], 0, 0)
        b.displacement(t[3], 0, 1)
        b.rotation(t[4], 0)
        b.rotation(t[5], 1)
        b.beamsplitter(t[6], t[7], 0, 1)
        b.squeeze(t[8], 0, 0)
        b.squeeze(t[9], 0, 1)
        b.rotation(t[10], 0)
        b.rotation(t[11], 1)
        b.kerr_interaction(t[12], 0)
        b.kerr_interaction(t[13], 1)
    st = b.state()
    return [st.quad_expectation(k, HALF_PI)[0] / ARGS.tau for k in (0, 1)]


def bench_fock(prog, reupload, theta, inputs):
    eng = sf.Engine("fock", backend_options={"cutoff_dim": ARGS.cutoff})
    it = iter(range(10**9))

    def next_x():
        return encode(inputs[next(it) % len(inputs)])

    def numeric():
        # A fresh numeric program per step, as an SF user writes a rollout.
        p = build_program(reupload, theta, next_x())
        if eng.run_progs:
            eng.reset()
        st = eng.run(p).state
        return [st.quad_expectation(k, HALF_PI)[0] / ARGS.tau for k in (0, 1)]

    def templated():
        # One program with free parameters, bound per step through `args`.
        x = next_x()
        args = {f"th_{i}": theta[i] for i in range(NPARAMS)}
        args.update(x_0=x[0], x_1=x[1])
        if eng.run_progs:
            eng.reset()
        st = eng.run(prog, args=args).state
        return [st.quad_expectation(k, HALF_PI)[0] / ARGS.tau for k in (0, 1)]

    backend = sf.backends.load_backend("fock")
    backend.begin_circuit(2, cutoff_dim=ARGS.cutoff)

    def direct():
        return run_on_backend(backend, reupload, theta, next_x())

    # The three give the same logits for the same input.
    x0 = encode(inputs[0])
    ref = run_on_backend(backend, reupload, theta, x0)
    eng2 = sf.Engine("fock", backend_options={"cutoff_dim": ARGS.cutoff})
    st = eng2.run(build_program(reupload, theta, x0)).state
    alt = [st.quad_expectation(k, HALF_PI)[0] / ARGS.tau for k in (0, 1)]
    assert max(abs(a - b) for a, b in zip(ref, alt)) < 1e-12, (ref, alt)
    return {
        "fock_forward_us": stats(timed(numeric, ARGS.repeats)),
        "fock_forward_templated_us": stats(timed(templated, ARGS.repeats)),
        "fock_backend_only_us": stats(timed(direct, ARGS.repeats)),
    }


def bench_tf(prog, reupload, theta, inputs):
    import tensorflow as tf

    # SF's quad_expectation casts a real-valued complex tensor to real, which TF warns about
    # on every call.
    tf.get_logger().setLevel("ERROR")
    tf.config.threading.set_intra_op_parallelism_threads(ARGS.threads)
    tf.config.threading.set_inter_op_parallelism_threads(ARGS.threads)
    real = np.float32 if ARGS.tf_dtype == "complex64" else np.float64
    tf_theta = tf.Variable(np.asarray(theta, dtype=real))
    opts = {"cutoff_dim": ARGS.cutoff, "dtype": getattr(tf, ARGS.tf_dtype)}
    res = {}

    def run(eng, x0, x1):
        x0, x1 = tf.cast(x0, real), tf.cast(x1, real)
        if eng.run_progs:
            eng.reset()
        if ARGS.tf_templated:
            args = {f"th_{i}": tf_theta[i] for i in range(NPARAMS)}
            args.update(x_0=x0, x_1=x1)
            st = eng.run(prog, args=args).state
        else:
            # A fresh program whose arguments are the tensors themselves (no sympy binding).
            p = build_program(reupload, [tf_theta[i] for i in range(NPARAMS)], [x0, x1])
            st = eng.run(p).state
        return tf.stack([st.quad_expectation(k, HALF_PI)[0] for k in (0, 1)], axis=-1) / ARGS.tau

    eng = sf.Engine("tf", backend_options=opts)
    counter = iter(range(10**9))

    def next_x():
        return encode(inputs[next(counter) % len(inputs)])

    def fwd():
        x = next_x()
        res["logits"] = run(eng, x[0], x[1]).numpy().tolist()

    res["tf_forward_us"] = stats(timed(fwd, ARGS.repeats))

    def grad():
        x = next_x()
        with tf.GradientTape() as tape:
            logp = tf.nn.log_softmax(run(eng, x[0], x[1]))[0]
        g = tape.gradient(logp, tf_theta)
        assert g.shape == (NPARAMS,)

    res["tf_grad_us"] = stats(timed(grad, ARGS.repeats))

    def jac():
        x = next_x()
        with tf.GradientTape(persistent=True) as tape:
            logits = run(eng, x[0], x[1])
            l0, l1 = logits[0], logits[1]
        j = [tape.gradient(l0, tf_theta), tape.gradient(l1, tf_theta)]
        del tape
        assert all(v.shape == (NPARAMS,) for v in j)

    res["tf_jacobian_us"] = stats(timed(jac, ARGS.repeats))

    bsz = ARGS.batch
    beng = sf.Engine("tf", backend_options=dict(opts, batch_size=bsz))
    actions = np.arange(bsz) % 2

    def batch_grad():
        xs = np.stack([next_x() for _ in range(bsz)])
        with tf.GradientTape() as tape:
            logits = run(beng, tf.constant(xs[:, 0]), tf.constant(xs[:, 1]))  # (B, 2)
            logp = tf.nn.log_softmax(logits, axis=-1)
            loss = tf.reduce_sum(tf.gather(logp, actions, axis=1, batch_dims=1))
        g = tape.gradient(loss, tf_theta)
        assert g.shape == (NPARAMS,)

    res["tf_batch_grad_us"] = stats(timed(batch_grad, ARGS.batch_repeats, warmup=1))
    return res


def machine():
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "nproc": os.cpu_count(),
        "cpu": model,
        "python": platform.python_version(),
        "loadavg_start": list(os.getloadavg()),
    }


def versions():
    out = {"strawberryfields": sf.__version__, "numpy": np.__version__}
    for mod in ("thewalrus", "scipy", "tensorflow"):
        try:
            out[mod] = __import__(mod).__version__
        except ImportError:
            out[mod] = None
    return out


def main():
    rng = np.random.default_rng(ARGS.seed)
    theta = rng.normal(0.0, 0.1, size=NPARAMS)
    inputs = rng.normal(0.0, 1.0, size=(64, 2))
    report = {
        "machine": machine(),
        "versions": versions(),
        "settings": {
            "cutoff": ARGS.cutoff,
            "batch": ARGS.batch,
            "repeats": ARGS.repeats,
            "batch_repeats": ARGS.batch_repeats,
            "threads": ARGS.threads,
            "seed": ARGS.seed,
            "tf_dtype": ARGS.tf_dtype,
            "tf_templated": ARGS.tf_templated,
            "command": " ".join([os.path.basename(sys.executable)] + sys.argv),
        },
        "results": {},
    }
    for name, reupload in (("cartpole_single", False), ("cartpole_reupload", True)):
        prog = build_program(reupload)
        row = bench_fock(prog, reupload, theta, inputs)
        if not ARGS.no_tf:
            tfres = bench_tf(prog, reupload, theta, inputs)
            row.update({k: v for k, v in tfres.items() if k.endswith("_us")})
        # Sanity: both backends give the same logits for one input.
        row["check"] = cross_check(prog, theta, inputs[0])
        report["results"][name] = row
        print(f"{name}: done", file=sys.stderr)
    report["machine"]["loadavg_end"] = list(os.getloadavg())
    text = json.dumps(report, indent=1)
    print(text)
    if ARGS.out:
        with open(ARGS.out, "w") as f:
            f.write(text + "\n")


def cross_check(prog, theta, s):
    """Logits and trace of one input on the numpy Fock backend (and TF where used)."""
    x = encode(s)
    args = {f"th_{i}": theta[i] for i in range(NPARAMS)}
    args.update(x_0=x[0], x_1=x[1])
    eng = sf.Engine("fock", backend_options={"cutoff_dim": ARGS.cutoff})
    st = eng.run(prog, args=args).state
    out = {
        "s": [float(v) for v in s],
        "fock_logits": [float(st.quad_expectation(k, HALF_PI)[0]) / ARGS.tau for k in (0, 1)],
        "fock_trace": float(np.real(st.trace())),
    }
    if not ARGS.no_tf:
        import tensorflow as tf

        teng = sf.Engine("tf", backend_options={"cutoff_dim": ARGS.cutoff, "dtype": getattr(tf, ARGS.tf_dtype)})
        tst = teng.run(prog, args=args).state
        out["tf_logits"] = [float(tst.quad_expectation(k, HALF_PI)[0]) / ARGS.tau for k in (0, 1)]
        out["max_abs_diff"] = max(abs(a - b) for a, b in zip(out["fock_logits"], out["tf_logits"]))
    return out


if __name__ == "__main__":
    main()
