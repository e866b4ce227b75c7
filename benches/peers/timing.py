"""Timing and the paper's input squashing shared by the peer scripts (peers.py,
noise_peers.py, piquasso_peer.py): each calls `timed` then `stats` on what it measures.

Import after the script has set its thread-count environment variables (numpy reads them on
import)."""

import time

import numpy as np


def encode(s):
    """x = sign(s) * (4/pi) * |arctan(s)|^(1/3), elementwise (the paper's squashing)."""
    s = np.asarray(s, dtype=np.float64)
    return np.sign(s) * (4 / np.pi) * np.abs(np.arctan(s)) ** (1 / 3)


def timed(fn, repeats, warmup=2):
    """(wall, cpu) seconds of `repeats` calls of `fn` after `warmup` untimed ones."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        out.append((time.perf_counter() - t0, time.process_time() - c0))
    return out


def stats(samples):
    """Median and spread of (wall, cpu) second pairs, in microseconds. `cpu_median` is this
    process's CPU time (time.process_time), less sensitive than wall time to other processes
    sharing the cores; with one thread it is close to the wall time of a quiet machine."""
    wall = np.asarray([w for w, _ in samples]) * 1e6
    cpu = np.asarray([c for _, c in samples]) * 1e6
    return {
        "median": float(np.median(wall)),
        "p10": float(np.percentile(wall, 10)),
        "p90": float(np.percentile(wall, 90)),
        "cpu_median": float(np.median(cpu)),
        "n": int(wall.size),
    }
