"""The learning-results table of docs/environments.md from `cvc train` run directories.

Usage: python3 benches/env_table.py RUN_DIR...   (standard library only)

Per run: the environment, the policy, the agents, the episode budget and the environment
steps it came to (mean over agents), the final MA20 (each agent's mean return over its last 20
episodes; mean +- population standard deviation over the agents), how many agents' MA20
reached the environment's reward threshold, the median environment steps at which it first
did, and the CPU time per agent and per step. The steps are the sum of the `length` column of
`agent_NNN/episodes.csv` up to and including the episode; the threshold is summary.json's
`reward_threshold`.
"""

import csv
import json
import statistics
import sys
from pathlib import Path


def agent_rows(path):
    with open(path, newline="") as f:
        return [(float(r["return"]), int(r["length"]), float(r["cpu_s"])) for r in csv.DictReader(f)]


def first_crossing(rows, threshold, window=20):
    """Environment steps up to the first episode whose MA(window) reaches `threshold`."""
    steps, tail = 0, []
    for ret, length, _ in rows:
        steps += length
        tail = (tail + [ret])[-window:]
        if sum(tail) / len(tail) >= threshold:
            return steps
    return None


def summarise(run):
    s = json.loads((run / "summary.json").read_text())
    thr = s.get("reward_threshold")
    finals, steps, cpus, hits = [], [], [], []
    for a in s["agents_summary"]:
        rows = agent_rows(run / f"agent_{a['agent']:03d}" / "episodes.csv")
        finals.append(a["final_ma20"])
        steps.append(sum(r[1] for r in rows))
        cpus.append(a["cpu_s"])
        if thr is not None:
            hit = first_crossing(rows, thr)
            if hit is not None:
                hits.append(hit)
    n = len(finals)
    return {
        "env": s["env"],
        "policy": s["policy"],
        "agents": n,
        "episodes": s["episodes"],
        "steps": statistics.fmean(steps),
        "final": statistics.fmean(finals),
        "std": statistics.pstdev(finals),
        "threshold": thr,
        "reached": len(hits),
        "median_steps": statistics.median(hits) if hits else None,
        "cpu_s": statistics.fmean(cpus),
        "us_per_step": 1e6 * sum(cpus) / sum(steps),
    }


def main(argv):
    print("| environment | policy | episodes (mean steps) | final MA20, mean ± std | "
          "threshold reached (median steps) | CPU s per agent | CPU us per step |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for d in argv:
        r = summarise(Path(d))
        if r["threshold"] is None:
            reach = "no threshold"
        elif r["reached"]:
            reach = f"{r['reached']} of {r['agents']} ({r['median_steps']:,.0f})"
        else:
            reach = f"0 of {r['agents']} (≥{r['threshold']:g} never)"
        print(f"| {r['env']} | {r['policy']} | {r['episodes']} ({r['steps']:,.0f}) | "
              f"{r['final']:.1f} ± {r['std']:.1f} | {reach} | {r['cpu_s']:.1f} | {r['us_per_step']:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
