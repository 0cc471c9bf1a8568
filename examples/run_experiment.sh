#!/usr/bin/env bash
# The learned-vs-analytic experiment of docs/experiments.md, end to end: 7 methods × 5 training
# seeds, one comparison against every analytic controller on 6 scenarios (evaluation seeds 0–9,
# random initial states), then the IQM / bootstrap report and learning curves.
# Re-running skips the runs that are complete (model.zip present). Wall time: see
# docs/experiments.md (training about 1 h 5 min on a 2-core machine, plus 25 min per seed of
# direction-aware, which trains to its time budget; then the comparison, a few minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-runs/experiment}
OUT=${OUT:-results/experiment}
SEEDS=${SEEDS:-"0 1 2 3 4"}
METHODS=${METHODS:-"ppo residual-ppo direction-ppo direction-aware graph-ppo sac td3"}  # a subset trains only those
MAS_ENVS=${MAS_ENVS:-mas-envs}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
mkdir -p "$RUNS"

train() {  # method seed args...
  local dir="$RUNS/$1-s$2"
  [[ " $METHODS " == *" $1 "* ]] || return 0
  shift 2
  if [[ -f "$dir/model.zip" ]]; then echo "skip $dir (done)"; return; fi
  rm -rf "$dir"
  $MAS_ENVS train "$@" --out "$dir" --no-progress
}

for s in $SEEDS; do
  train ppo "$s" --algo ppo --seed "$s"
  train residual-ppo "$s" --config examples/residual_ppo.yaml --seed "$s"
  train direction-ppo "$s" --config examples/direction_ppo.yaml --seed "$s"
  train direction-aware "$s" --config examples/direction_aware_residual_ppo.yaml --seed "$s"
  train graph-ppo "$s" --config examples/graph_ppo.yaml --seed "$s"
done
for s in $SEEDS; do
  train sac "$s" --algo sac --seed "$s"
  train td3 "$s" --algo td3 --seed "$s"
done

[[ -n "${SKIP_EVAL:-}" ]] && exit 0
policies=()
for d in "$RUNS"/*-s*/; do policies+=(--policy "${d%/}"); done
$MAS_ENVS compare --random-init --seeds 10 \
  --scenario paper-nominal --scenario paper-fault-attack --scenario severe-fault --scenario dos \
  --scenario reversed-direction --scenario direction-switch \
  --controllers adaptive-fuzzy,adaptive-fuzzy-nussbaum,smc-paper,conventional,pd,zero \
  "${policies[@]}" --out "$OUT" --no-figures --no-progress
mas-envs report --runs "$RUNS" --compare "$OUT" --out docs/figures/experiment
