#!/usr/bin/env bash
# Regenerates the figures and tables in docs/figures/ from fresh `cvc train` runs:
#   bash docs/figures/regenerate.sh            # classical 2-8-2 baseline (about 1 min on 2 cores)
#   QUANTUM=1 bash docs/figures/regenerate.sh  # also the two photonic setups (20 agents each:
#                                              # ~25 minutes on 2 cores; QUANTUM_AGENTS=N for fewer)
# Training is deterministic for a given --seed (independent of --jobs), so the figures come back
# identical. Run directories go to $RUNS (default runs/reproduction, not committed).
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --bin cvc
cvc=target/release/cvc
runs=${RUNS:-runs/reproduction}
mkdir -p "$runs"
common=(--episodes 1000 --seed 0 --filter paper --no-progress)

rm -rf "$runs/classical"
"$cvc" train --policy mlp:8 --label "classical 2-8-2" --out "$runs/classical" --agents 20 "${common[@]}"
dirs=("$runs/classical")

if [[ "${QUANTUM:-0}" == 1 ]]; then
    rm -rf "$runs/single" "$runs/reupload"
    quantum=("${common[@]}" --agents "${QUANTUM_AGENTS:-20}")
    "$cvc" train circuits/cartpole_single.cv --label "single encoding" --out "$runs/single" "${quantum[@]}"
    "$cvc" train circuits/cartpole_reupload.cv --label "re-uploading" --out "$runs/reupload" "${quantum[@]}"
    dirs+=("$runs/single" "$runs/reupload")
fi

"$cvc" report "${dirs[@]}" --out docs/figures --filter paper
