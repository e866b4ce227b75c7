#!/usr/bin/env python3
"""Times Strawberry Fields 0.23 on the lossy paper circuits (mixed states).

The circuits are circuits/cartpole_single.cv and circuits/cartpole_reupload.cv with cvc's
noise model (`cvc ... --loss L --loss-per layer|gate`, docs/noise.md): LossChannel(1 - L)
on both modes after every layer (one iteration of the `for l` loop, the re-uploaded encoding
included; the single-encoding circuit's top-level encoding is not in a layer), or on each
mode a gate acts on after every gate. In SF a loss channel makes the state a density matrix,
so these run SF's mixed-state Fock simulation.

Measured (median of wall time and of this process's CPU time, microseconds):
  fock_forward_us   numpy Fock backend, gates called directly on the backend object
                    (no Program/Engine layer): the circuit and both <P_k>
  tf_forward_us     TensorFlow backend through a program whose arguments are the tensors
  tf_grad_us        TF forward + tf.GradientTape gradient of log pi(a | s) w.r.t. the 42
                    parameters
Parameters ~ normal(0, 0.1), inputs s ~ normal(0, 1), from a seeded numpy Generator.

Usage: python noise_peers.py [--cutoffs 10,16] [--loss 0.05] [--per layer,gate]
       [--repeats N] [--no-tf] [--out FILE]
"""

import argparse
import json
import os
import platform
import sys


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cutoffs", default="10,16")
    ap.add_argument("--loss", type=float, default=0.05)
    ap.add_argument("--per", default="layer,gate")
    ap.add_argument("--circuits", default="single,reupload")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--tf-repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-tf", action="store_true")
    ap.add_argument("--tf-max-cutoff", type=int, default=16)
    ap.add_argument("--out")
    return ap.parse_args()


ARGS = parse_args()
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[var] = str(ARGS.threads)
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

import numpy as np  # noqa: E402
import strawberryfields as sf  # noqa: E402
from strawberryfields import ops  # noqa: E402
from timing import encode, stats, timed  # noqa: E402

LAYERS, PER_LAYER = 3, 14
NPARAMS = LAYERS * PER_LAYER
HALF_PI = np.pi / 2


def gate_list(reupload, theta, x):
    """The circuit as (gate, args, modes, in_layer) in order."""
    g = [("S", (0.5, 0.0), (0,), False), ("S", (0.5, 0.0), (1,), False)]
    for layer in range(LAYERS):
        if reupload or layer == 0:
            g += [("D", (x[0], HALF_PI), (0,), reupload), ("D", (x[1], HALF_PI), (1,), reupload)]
        t = theta[layer * PER_LAYER : (layer + 1) * PER_LAYER]
        g += [
            ("BS", (t[0], t[1]), (0, 1), True),
            ("D", (t[2], 0.0), (0,), True),
            ("D", (t[3], 0.0), (1,), True),
            ("R", (t[4],), (0,), True),
            ("R", (t[5],), (1,), True),
            ("BS", (t[6], t[7]), (0, 1), True),
            ("S", (t[8], 0.0), (0,), True),
            ("S", (t[9], 0.0), (1,), True),
            ("R", (t[10],), (0,), True),
            ("R", (t[11],), (1,), True),
            ("K", (t[12],), (0,), True),
            ("K", (t[13],), (1,), True),
            ("LAYER_END", (), (0, 1), True),
        ]
    return g


def noisy(reupload, theta, x, per, loss):
    """The gate list with the loss channels ("L", (T,), (mode,)) inserted as cvc does."""
    out = []
    for name, args, modes, _ in gate_list(reupload, theta, x):
        if name == "LAYER_END":
            if per == "layer":
                out += [("L", (1.0 - loss,), (m,)) for m in modes]
            continue
        out.append((name, args, modes))
        if per == "gate":
            out += [("L", (1.0 - loss,), (m,)) for m in modes]
    return out


def run_backend(b, circuit, cutoff):
    b.reset(cutoff_dim=cutoff)
    for name, a, m in circuit:
        if name == "S":
            b.squeeze(a[0], a[1], m[0])
        elif name == "D":
            b.displacement(a[0], a[1], m[0])
        elif name == "BS":
            b.beamsplitter(a[0], a[1], m[0], m[1])
        elif name == "R":
            b.rotation(a[0], m[0])
        elif name == "K":
            b.kerr_interaction(a[0], m[0])
        elif name == "L":
            b.loss(a[0], m[0])
    st = b.state()
    return [st.quad_expectation(k, HALF_PI)[0] for k in (0, 1)]


def sf_program(circuit):
    prog = sf.Program(2)
    table = {"S": ops.Sgate, "D": ops.Dgate, "BS": ops.BSgate, "R": ops.Rgate, "K": ops.Kgate,
             "L": ops.LossChannel}
    with prog.context as q:
        for name, a, m in circuit:
            table[name](*a) | tuple(q[i] for i in m)
    return prog


def bench(reupload, per, cutoff, theta, inputs):
    it = iter(range(10**9))

    def next_x():
        return encode(inputs[next(it) % len(inputs)])

    backend = sf.backends.load_backend("fock")
    backend.begin_circuit(2, cutoff_dim=cutoff, pure=False)
    row = {}

    def fwd():
        return run_backend(backend, noisy(reupload, theta, next_x(), per, ARGS.loss), cutoff)

    row["fock_forward_us"] = stats(timed(fwd, ARGS.repeats, warmup=1))
    x0 = encode(inputs[0])
    row["fock_logits_input0"] = [float(v) for v in
                                 run_backend(backend, noisy(reupload, theta, x0, per, ARGS.loss),
                                             cutoff)]
    if ARGS.no_tf or cutoff > ARGS.tf_max_cutoff:
        return row
    import tensorflow as tf

    tf.get_logger().setLevel("ERROR")
    tf.config.threading.set_intra_op_parallelism_threads(ARGS.threads)
    tf.config.threading.set_inter_op_parallelism_threads(ARGS.threads)
    tf_theta = tf.Variable(np.asarray(theta, dtype=np.float32))
    eng = sf.Engine("tf", backend_options={"cutoff_dim": cutoff})

    def run(x):
        if eng.run_progs:
            eng.reset()
        xs = [tf.constant(np.float32(v)) for v in x]
        prog = sf_program(noisy(reupload, [tf_theta[i] for i in range(NPARAMS)], xs, per,
                                ARGS.loss))
        st = eng.run(prog).state
        return tf.stack([st.quad_expectation(k, HALF_PI)[0] for k in (0, 1)], axis=-1)

    def tf_fwd():
        return run(next_x()).numpy()

    def tf_grad():
        with tf.GradientTape() as tape:
            logp = tf.nn.log_softmax(run(next_x()))[0]
        g = tape.gradient(logp, tf_theta)
        assert g.shape == (NPARAMS,)

    row["tf_forward_us"] = stats(timed(tf_fwd, ARGS.tf_repeats, warmup=1))
    row["tf_grad_us"] = stats(timed(tf_grad, ARGS.tf_repeats, warmup=1))
    row["tf_logits_input0"] = [float(v) for v in run(x0).numpy()]
    return row


def main():
    rng = np.random.default_rng(ARGS.seed)
    theta = rng.normal(0.0, 0.1, size=NPARAMS)
    inputs = rng.normal(0.0, 1.0, size=(64, 2))
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "")
    except OSError:
        pass
    report = {
        "machine": {"nproc": os.cpu_count(), "cpu": model, "python": platform.python_version(),
                    "loadavg_start": list(os.getloadavg())},
        "versions": {"strawberryfields": sf.__version__, "numpy": np.__version__},
        "settings": {"loss": ARGS.loss, "repeats": ARGS.repeats, "tf_repeats": ARGS.tf_repeats,
                     "threads": ARGS.threads, "seed": ARGS.seed,
                     "command": " ".join([os.path.basename(sys.executable)] + sys.argv)},
        "results": {},
    }
    for circ in ARGS.circuits.split(","):
        for per in ARGS.per.split(","):
            for cutoff in (int(c) for c in ARGS.cutoffs.split(",")):
                key = f"cartpole_{circ} {per} c{cutoff}"
                report["results"][key] = bench(circ == "reupload", per, cutoff, theta, inputs)
                print(f"{key}: {json.dumps(report['results'][key])}", file=sys.stderr)
    report["machine"]["loadavg_end"] = list(os.getloadavg())
    text = json.dumps(report, indent=1)
    print(text)
    if ARGS.out:
        with open(ARGS.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
