#!/usr/bin/env python3
"""Times Piquasso (PureFockSimulator; numpy and JAX connectors) on the paper's policy circuits.

The same gates and 42-parameter layout as peers.py / circuits/cartpole_*.cv, in Piquasso's
gate names (Squeezing, Displacement, Beamsplitter, Phaseshifter, Kerr). Piquasso truncates by
the TOTAL photon number (basis states with n0 + n1 < cutoff), not per mode as Strawberry
Fields and cvc do: `cutoff=16` is a smaller space (136 amplitudes) than SF's cutoff 16 (256);
`cutoff=31` is the smallest that contains SF's (496 amplitudes). Both are timed. Piquasso's
conventions (signs, phases) are not checked against SF here: this script times, it does not
compare values. Needs its own environment (Piquasso 8 wants numpy 2; SF 0.23 needs numpy < 2):
requirements-piquasso.txt.

Measured (median and CPU-time median over repeats, microseconds):
  forward_us        numpy connector: build the program with this step's numbers, execute,
                    read both <P_k>
  jax_forward_us    JAX connector, jitted function of (theta, x)
  jax_grad_us       JAX, jitted gradient of log pi(a | s) w.r.t. the 42 parameters
  jax_batch_grad_us JAX, jitted gradient of the summed log-probabilities over B inputs (vmap)

Usage: python piquasso_peer.py [--repeats N] [--out FILE]
"""

import argparse
import json
import os
import platform
import sys

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--repeats", type=int, default=20)
ap.add_argument("--batch", type=int, default=8)
ap.add_argument("--seed", type=int, default=7)
ap.add_argument("--threads", type=int, default=1)
ap.add_argument("--no-jax", action="store_true")
ap.add_argument("--out")
ARGS = ap.parse_args()
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[var] = str(ARGS.threads)
os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)
os.environ.setdefault("JAX_ENABLE_X64", "1")

import numpy as np  # noqa: E402
import piquasso as pq  # noqa: E402
from timing import stats, timed  # noqa: E402

LAYERS, PER_LAYER = 3, 14
NPARAMS = LAYERS * PER_LAYER
HALF_PI = np.pi / 2


def encode(s, np_=np):
    return np_.sign(s) * (4 / np.pi) * np_.abs(np_.arctan(s)) ** (1 / 3)


def build(reupload, th, x):
    with pq.Program() as prog:
        pq.Q(0) | pq.Squeezing(r=0.5, phi=0.0)
        pq.Q(1) | pq.Squeezing(r=0.5, phi=0.0)
        for layer in range(LAYERS):
            if reupload or layer == 0:
                pq.Q(0) | pq.Displacement(r=x[0], phi=HALF_PI)
                pq.Q(1) | pq.Displacement(r=x[1], phi=HALF_PI)
            t = th[layer * PER_LAYER : (layer + 1) * PER_LAYER]
            pq.Q(0, 1) | pq.Beamsplitter(theta=t[0], phi=t[1])
            pq.Q(0) | pq.Displacement(r=t[2], phi=0.0)
            pq.Q(1) | pq.Displacement(r=t[3], phi=0.0)
            pq.Q(0) | pq.Phaseshifter(phi=t[4])
            pq.Q(1) | pq.Phaseshifter(phi=t[5])
            pq.Q(0, 1) | pq.Beamsplitter(theta=t[6], phi=t[7])
            pq.Q(0) | pq.Squeezing(r=t[8], phi=0.0)
            pq.Q(1) | pq.Squeezing(r=t[9], phi=0.0)
            pq.Q(0) | pq.Phaseshifter(phi=t[10])
            pq.Q(1) | pq.Phaseshifter(phi=t[11])
            pq.Q(0) | pq.Kerr(xi=t[12])
            pq.Q(1) | pq.Kerr(xi=t[13])
    return prog


def logits(sim, reupload, th, x):
    st = sim.execute(build(reupload, th, x)).state
    return [st.quadratures_mean_variance(modes=(k,), phi=HALF_PI)[0] for k in (0, 1)]


def main():
    rng = np.random.default_rng(ARGS.seed)
    theta = rng.normal(0.0, 0.1, size=NPARAMS)
    inputs = rng.normal(0.0, 1.0, size=(64, 2))
    counter = iter(range(10**9))

    def next_s():
        return inputs[next(counter) % len(inputs)]

    report = {
        "machine": {
            "nproc": os.cpu_count(),
            "python": platform.python_version(),
            "loadavg_start": list(os.getloadavg()),
        },
        "versions": {"piquasso": pq.__version__, "numpy": np.__version__},
        "settings": {"repeats": ARGS.repeats, "batch": ARGS.batch, "seed": ARGS.seed,
                     "threads": ARGS.threads, "command": " ".join(sys.argv)},
        "results": {},
    }
    jax = None
    if not ARGS.no_jax:
        try:
            import jax
            import jax.numpy as jnp

            report["versions"]["jax"] = jax.__version__
        except ImportError:
            jax = None
    for cutoff in (16, 31):
        for name, reupload in (("cartpole_single", False), ("cartpole_reupload", True)):
            row = {}
            sim = pq.PureFockSimulator(d=2, config=pq.Config(cutoff=cutoff))
            row["forward_us"] = stats(timed(
                lambda: logits(sim, reupload, theta, encode(next_s())), ARGS.repeats
            ))
            if jax is not None:
                jsim = pq.PureFockSimulator(
                    d=2, config=pq.Config(cutoff=cutoff), connector=pq.JaxConnector()
                )

                def f(th, x):
                    return jnp.stack(logits(jsim, reupload, th, x))

                def logp(th, x, a):
                    return jax.nn.log_softmax(f(th, x))[a]

                fwd = jax.jit(f)
                grad = jax.jit(jax.grad(logp))
                batch_loss = jax.jit(
                    jax.grad(lambda th, xs, a: jnp.sum(jax.vmap(logp, (None, 0, 0))(th, xs, a)))
                )
                jt = jnp.asarray(theta)
                acts = jnp.asarray(np.arange(ARGS.batch) % 2)

                def xs():
                    return jnp.asarray(encode(np.stack([next_s() for _ in range(ARGS.batch)])))

                row["jax_forward_us"] = stats(timed(
                    lambda: fwd(jt, jnp.asarray(encode(next_s()))).block_until_ready(),
                    ARGS.repeats,
                ))
                row["jax_grad_us"] = stats(timed(
                    lambda: grad(jt, jnp.asarray(encode(next_s())), 0).block_until_ready(),
                    ARGS.repeats,
                ))
                row["jax_batch_grad_us"] = stats(timed(
                    lambda: batch_loss(jt, xs(), acts).block_until_ready(), ARGS.repeats
                ))
                s0 = jnp.asarray(encode(inputs[0]))
                row["check"] = {
                    "numpy_logits": [float(v) for v in logits(sim, reupload, theta, encode(inputs[0]))],
                    "jax_logits": [float(v) for v in fwd(jt, s0)],
                }
            report["results"][f"{name}@cutoff{cutoff}"] = row
            print(f"{name} cutoff {cutoff}: done", file=sys.stderr)
    report["machine"]["loadavg_end"] = list(os.getloadavg())
    text = json.dumps(report, indent=1)
    print(text)
    if ARGS.out:
        with open(ARGS.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
