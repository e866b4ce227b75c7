#!/usr/bin/env bash
# One benchmark sitting: every row of docs/benchmarks.md's target table, cvc and the peer
# (Strawberry Fields) measured on the same machine one after the other.
#
#   bash benches/sitting.sh                      # cvc only
#   PEER_PYTHON=/tmp/peervenv/bin/python bash benches/sitting.sh   # + Strawberry Fields
#
# The peer environment: benches/peers/README.md (pip install -r benches/peers/requirements.txt).
# Results (JSON) go to $OUT (default runs/sitting); the table is printed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-runs/sitting}
mkdir -p "$out"
cargo build --release --bin cvc
cvc=target/release/cvc

# 1. Per-call figures: forward, forward + gradient, batch of 8 (one core, cutoff 16).
for c in single reupload; do
    "$cvc" bench "circuits/cartpole_$c.cv" --samples "${SAMPLES:-200}" --format json > "$out/cvc_bench_$c.json"
done

# 2. The peer on the same circuits (SF Fock numpy backend and TensorFlow backend, one thread).
if [[ -n "${PEER_PYTHON:-}" ]]; then
    "$PEER_PYTHON" benches/peers/peers.py --repeats "${PEER_REPEATS:-20}" --out "$out/peers.json" > /dev/null
fi

# 3. Whole agents: CPU seconds of one agent's 1000 paper-default episodes (agent thread clock).
rm -rf "$out/train_classical" "$out/train_single" "$out/train_reupload"
common=(--agents 1 --episodes 1000 --seed 0 --no-progress)
"$cvc" train --policy mlp:8 --out "$out/train_classical" "${common[@]}" > /dev/null
"$cvc" train circuits/cartpole_single.cv --out "$out/train_single" "${common[@]}" > /dev/null &
"$cvc" train circuits/cartpole_reupload.cv --out "$out/train_reupload" "${common[@]}" > /dev/null
wait

python3 - "$out" <<'EOF'
import json, os, sys
out = sys.argv[1]
def load(name):
    p = os.path.join(out, name)
    return json.load(open(p)) if os.path.exists(p) else None
peers = load("peers.json")
print("| figure | circuit | cvc median | cvc p10-p90 | peer median |")
print("|---|---|---|---|---|")
for c in ("single", "reupload"):
    b = load(f"cvc_bench_{c}.json")
    p = peers["results"].get("cartpole_" + c, {}) if peers else {}
    def peer(key):
        v = p.get(key)
        return f"{v['median'] / 1000:.2f} ms" if isinstance(v, dict) and "median" in v else "-"
    rows = [("forward", "forward_us", peer("fock_forward_us") + " (SF Fock)"),
            ("forward + grad (VJP)", "grad_us", peer("tf_grad_us") + " (SF TF, grad of log pi); "
             + peer("tf_jacobian_us") + " (SF TF, 2 x 42 Jacobian)"),
            ("batch 8 forward + grad", "batch_grad_us", peer("tf_batch_grad_us") + " (SF TF)")]
    for name, key, pv in rows:
        print(f"| {name} | {c} | {b[key]:.1f} us | {b[key.replace('_us', '_p10_us')]:.1f}-{b[key.replace('_us', '_p90_us')]:.1f} us | {pv} |")
for c in ("classical", "single", "reupload"):
    s = load(f"train_{c}/summary.json")
    a = s["agents_summary"][0]
    print(f"| 1000-episode agent | {c} | {a['cpu_s']:.1f} CPU-s | first MA20>=195 at {a['first_ma_195']} | - |")
EOF
