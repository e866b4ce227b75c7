#!/bin/bash
# The learning study of docs/environments.md: per native environment, the example photonic
# policy (circuits/*.cv) and the classical mlp:8 baseline, 10 agents of run seed 1 each, at the
# episode budgets stated there; then the table (benches/env_table.py) and cvc report's figures.
# Usage: bash benches/env_study.sh [OUT_DIR]   (after cargo build --release; ~5 CPU-minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
CVC=${CVC:-target/release/cvc}
R=${1:-/tmp/env-study}
mkdir -p "$R"
run() {
    local name=$1
    shift
    "$CVC" train "$@" --agents 10 --seed 1 --no-progress --out "$R/$name"
}
run cartpole-circuit circuits/cartpole_v1.cv --env CartPole-v1 --obs all --episodes 300
run cartpole-mlp --policy mlp:8 --env CartPole-v1 --episodes 300
run acrobot-circuit circuits/acrobot.cv --env Acrobot-v1 --episodes 100
run acrobot-mlp --policy mlp:8 --env Acrobot-v1 --episodes 100
run mountaincar-circuit circuits/mountaincar.cv --env MountainCar-v0 --episodes 150
run mountaincar-mlp --policy mlp:8 --env MountainCar-v0 --episodes 150
run mcc-circuit circuits/mountaincar_continuous.cv --env MountainCarContinuous-v0 --episodes 50
run mcc-mlp --policy mlp:8 --env MountainCarContinuous-v0 --episodes 50
run pendulum-circuit circuits/pendulum.cv --env Pendulum-v1 --episodes 200
run pendulum-mlp --policy mlp:8 --env Pendulum-v1 --episodes 200
python3 benches/env_table.py "$R"/{cartpole,acrobot,mountaincar,mcc,pendulum}-{circuit,mlp}
"$CVC" report "$R"/*-circuit "$R"/*-mlp --filter none --out "$R/report" > /dev/null
