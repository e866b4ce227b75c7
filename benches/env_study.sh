#!/bin/bash
# The learning study of docs/environments.md: per native environment, the example photonic
# policy (circuits/*.cv) and the classical mlp:8 baseline, 10 agents of run seed 1 each, at the
# episode budgets and settings stated there, and the untrained circuits (the same 10 agents'
# initial parameters: 20 copies per agent, so all 20 episodes come before the first update);
# then the table (benches/env_table.py) and cvc report's figures.
# Usage: bash benches/env_study.sh [OUT_DIR]   (after cargo build --release; ~10 CPU-minutes)
# ONLY="mountaincar pendulum" runs just the rows whose names start with one of these words.
set -euo pipefail
cd "$(dirname "$0")/.."
CVC=${CVC:-target/release/cvc}
R=${1:-/tmp/env-study}
mkdir -p "$R"
run() {
    local name=$1
    shift
    if [ -n "${ONLY:-}" ]; then
        local w hit=
        for w in $ONLY; do [[ $name == "$w"* ]] && hit=1; done
        [ -n "$hit" ] || return 0
    fi
    "$CVC" train "$@" --agents 10 --seed 1 --no-progress --out "$R/$name"
}
untrained() { run "$@" --num-envs 20 --episodes 20; }
# Settings beyond the defaults (each circuit's header says why).
MC="--num-envs 8 --critic-input bounds --alpha 0"
PEND="--gamma 0.9 --num-envs 4 --minibatch 64 --epochs 10 --critic-lr 0.01 --log-std-init -0.5"
run cartpole-circuit circuits/cartpole_v1.cv --env CartPole-v1 --obs all --episodes 300
run cartpole-mlp --policy mlp:8 --env CartPole-v1 --episodes 300
untrained cartpole-untrained circuits/cartpole_v1.cv --env CartPole-v1 --obs all
run acrobot-circuit circuits/acrobot.cv --env Acrobot-v1 --episodes 100
run acrobot-mlp --policy mlp:8 --env Acrobot-v1 --episodes 100
untrained acrobot-untrained circuits/acrobot.cv --env Acrobot-v1
# shellcheck disable=SC2086
{
    run mountaincar-circuit circuits/mountaincar.cv --env MountainCar-v0 $MC --episodes 300
    run mountaincar-mlp --policy mlp:8 --env MountainCar-v0 $MC --episodes 300
    untrained mountaincar-untrained circuits/mountaincar.cv --env MountainCar-v0
}
run mcc-circuit circuits/mountaincar_continuous.cv --env MountainCarContinuous-v0 --episodes 50
run mcc-mlp --policy mlp:8 --env MountainCarContinuous-v0 --episodes 50
untrained mcc-untrained circuits/mountaincar_continuous.cv --env MountainCarContinuous-v0
# shellcheck disable=SC2086
{
    run pendulum-circuit circuits/pendulum.cv --env Pendulum-v1 $PEND --episodes 400
    run pendulum-mlp --policy mlp:8 --env Pendulum-v1 $PEND --episodes 400
    untrained pendulum-untrained circuits/pendulum.cv --env Pendulum-v1 --log-std-init -0.5
}
runs=()
for d in "$R"/{cartpole,acrobot,mountaincar,mcc,pendulum}-{untrained,circuit,mlp}; do
    [ -f "$d/summary.json" ] && runs+=("$d")
done
python3 benches/env_table.py "${runs[@]}"
"$CVC" report "$R"/*-circuit "$R"/*-mlp --filter none --out "$R/report" > /dev/null
