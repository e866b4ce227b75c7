"""Per-call overhead of the Python package over the Rust work it wraps.

For circuits/cartpole_reupload.cv (2 modes, cutoff 16, 42 params), single inputs and batches
of 64: the Rust executor's own time per call (`eval_batch` / `eval_vjp_batch`, timed inside
Rust), the same work through `Circuit.forward` / `Circuit.run` / `Circuit.vjp`, and through
the jitted JAX adapter (`cvc.jax.function`, forward and `jax.grad`). Prints the best of
repeated timing rounds (the least disturbed by other work on the machine), in microseconds per call, and the overhead (Python - Rust).

    python python/bench/overhead.py [--rounds 7] [--calls 400]
"""

import argparse
import time
from pathlib import Path

import numpy as np

import cvc

ROOT = Path(__file__).resolve().parents[2]


def per_call(fn, calls, rounds):
    fn()
    ts = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        ts.append((time.perf_counter() - t) / calls)
    return min(ts) * 1e6


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--calls", type=int, default=400)
    ap.add_argument("--circuit", default=str(ROOT / "circuits" / "cartpole_reupload.cv"))
    a = ap.parse_args()
    c = cvc.Circuit.load(a.circuit)
    p = c.init_params(0)
    rng = np.random.default_rng(0)
    rows = []
    for b in (1, 64):
        x = rng.normal(size=(b, c.input_size))
        cot = np.ones((b, c.output_size))
        n = max(a.calls // b, 10)
        native_f = min(c._c.bench_native("forward", x, p, n) for _ in range(a.rounds)) * 1e6
        native_v = min(c._c.bench_native("vjp", x, p, n) for _ in range(a.rounds)) * 1e6
        xs = x[0] if b == 1 else x
        cs = cot[0] if b == 1 else cot
        rows.append((f"forward, batch {b}", native_f, per_call(lambda: c.forward(xs, p), n, a.rounds)))
        rows.append((f"run (dict out), batch {b}", native_f, per_call(lambda: c.run(xs, p), n, a.rounds)))
        rows.append((f"vjp, batch {b}", native_v, per_call(lambda: c.vjp(xs, p, cs), n, a.rounds)))
        try:
            import jax

            jax.config.update("jax_enable_x64", True)
            import cvc.jax as cjax

            f = cjax.function(c)
            jf = jax.jit(f)
            jg = jax.jit(jax.grad(lambda xx, pp: f(xx, pp).sum(), argnums=(0, 1)))
            xj, pj = jax.numpy.asarray(xs), jax.numpy.asarray(p)
            rows.append((f"jax.jit(f), batch {b}", native_f, per_call(lambda: jf(xj, pj).block_until_ready(), n, a.rounds)))
            rows.append((f"jax.jit(grad f), batch {b}", native_f + native_v, per_call(lambda: jax.block_until_ready(jg(xj, pj)), n, a.rounds)))
        except ImportError:
            print("jax not installed: the adapter's rows are left out")
    print(f"{'call':28s} {'Rust us':>10s} {'Python us':>10s} {'overhead us':>12s}")
    for name, r, py in rows:
        print(f"{name:28s} {r:10.1f} {py:10.1f} {py - r:12.1f}")


if __name__ == "__main__":
    main()
