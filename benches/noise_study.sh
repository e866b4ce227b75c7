#!/usr/bin/env bash
# noise_study.sh -- reproduces docs/noise.md's study: PPO agents on CartPole-v0 (the paper's
# task), one noise factor at a time around the noiseless agent, then `cvc report` per factor.
#
# Usage: benches/noise_study.sh [OUT_DIR]   (default runs/noise_study)
# Environment: CVC (the binary, default target/release/cvc), EPISODES (pure-state cells,
# default 200), LOSS_EPISODES (loss-per-layer cells, density matrix, default 60), AGENTS
# (default 10), LOSS_CUTOFF (default 8), JOBS (default 1; results do not depend on it).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/noise_study}
CVC=${CVC:-target/release/cvc}
EPISODES=${EPISODES:-200}
LOSS_EPISODES=${LOSS_EPISODES:-60}
AGENTS=${AGENTS:-10}
LOSS_CUTOFF=${LOSS_CUTOFF:-8}
JOBS=${JOBS:-1}
mkdir -p "$OUT"

cell() { # cell NAME EPISODES ARGS...
  local name=$1 episodes=$2
  shift 2
  if [ -f "$OUT/$name/summary.json" ]; then return; fi
  nice -n 19 "$CVC" train --agents "$AGENTS" --episodes "$episodes" --seed 1 --jobs "$JOBS" \
    --no-progress --label "$name" --out "$OUT/$name" "$@"
}

# The paper's re-uploading circuit at its own cutoff (16), pure state.
cell exact "$EPISODES"
cell eta0.9 "$EPISODES" --detector-efficiency 0.9
cell eta0.7 "$EPISODES" --detector-efficiency 0.7
cell shots1000 "$EPISODES" --shots 1000
cell shots100 "$EPISODES" --shots 100
cell shots10 "$EPISODES" --shots 10
# Loss after every layer needs the density matrix: the same circuit at a lower cutoff.
for loss in 0 0.05 0.1 0.2; do
  cell "c${LOSS_CUTOFF}-loss${loss}" "$LOSS_EPISODES" --cutoff "$LOSS_CUTOFF" \
    --loss "$loss" --loss-per layer
done

# Learning curves and tables, one report per factor (every agent: the paper's filter needs
# episode 500).
"$CVC" report --filter none --out "$OUT/report_efficiency" "$OUT/exact" "$OUT/eta0.9" "$OUT/eta0.7"
"$CVC" report --filter none --out "$OUT/report_shots" "$OUT/exact" "$OUT/shots1000" \
  "$OUT/shots100" "$OUT/shots10"
"$CVC" report --filter none --out "$OUT/report_loss" "$OUT/c${LOSS_CUTOFF}-loss"{0,0.05,0.1,0.2}

# The final-return table (every agent): final MA20 = mean return of the last 20 episodes, mean
# and population std over the agents; "kept" = the paper's filter on what these runs have
# (return <= 100 at episode 1; its episode-500 criterion needs 500 episodes); "MA20 195
# reached" = agents whose trailing 20-episode mean reached 195 at some episode, and the median
# of those episodes; "MA20 at episode LOSS_EPISODES" compares the cells at the loss cells' budget.
python3 - "$OUT" "$LOSS_EPISODES" exact eta0.9 eta0.7 shots1000 shots100 shots10 \
  "c${LOSS_CUTOFF}-loss"{0,0.05,0.1,0.2} <<'PY'
import json, os, statistics as st, sys
out, early, cells = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
print("| cell | agents | episodes (mean steps per agent) | final MA20, mean ± std | min - max "
      f"| MA20 at episode {early} | kept | MA20 195 reached (median episode) | CPU s per agent | CPU ms per step |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for name in cells:
    s = json.load(open(os.path.join(out, name, "summary.json")))
    a = s["agents_summary"]
    ma = [x["final_ma20"] for x in a]
    first = [x["first_ma_threshold"] for x in a if x["first_ma_threshold"] is not None]
    kept, steps, at_early = 0, 0, []
    for x in a:
        with open(os.path.join(out, name, "agent_%03d" % x["agent"], "episodes.csv")) as f:
            rows = [line.split(",") for line in f.readlines()[1:]]
        kept += float(rows[0][1]) <= 100
        steps += sum(int(r[2]) for r in rows)
        at_early.append(st.mean(float(r[1]) for r in rows[early - 20:early]))
    cpu = st.mean(x["cpu_s"] for x in a)
    med = "%g" % st.median(first) if first else "—"
    print(f"| {name} | {len(a)} | {s['episodes']} ({steps / len(a):,.0f}) "
          f"| {st.mean(ma):.1f} ± {st.pstdev(ma):.1f} | {min(ma):.1f} - {max(ma):.1f} "
          f"| {st.mean(at_early):.1f} ± {st.pstdev(at_early):.1f} | {kept} of {len(a)} "
          f"| {len(first)} of {len(a)} ({med}) | {cpu:.1f} "
          f"| {cpu * len(a) / steps * 1e3:.2f} |")
PY
