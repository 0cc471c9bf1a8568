#!/usr/bin/env bash
# The robustness maps of docs/robustness.md: three 20 x 20 grids, 10 seeds per cell (random
# initial states), the four analytic controllers and the committed learned policies:
# plain PPO trained on the `randomized` preset (examples/runs/ppo-randomized-s0), residual PPO
# on adaptive-fuzzy trained on the same preset (examples/runs/residual-ppo-s0), the robust
# residual policy trained on examples/scenarios/robust-randomized-mild.yaml (examples/runs/robust)
# the one trained with DoS on half of each episode (examples/runs/robust-dos-half) and the same
# with a frame stack of 4 (examples/runs/robust-dos-half-memory).
# Each map is one `mas-envs sweep`; an interrupted map continues where it stopped when this
# script is run again.
#   OUT=results/robustness N=20 SEEDS=10 bash examples/robustness_maps.sh
set -euo pipefail
OUT=${OUT:-results/robustness}
N=${N:-20}
SEEDS=${SEEDS:-10}
POLICIES=${POLICIES:-"examples/runs/ppo-randomized-s0 examples/runs/residual-ppo-s0 examples/runs/robust examples/runs/robust-dos-half examples/runs/robust-dos-half-memory"}
DIFF=${DIFF:-robust-dos-half-memory,adaptive-fuzzy}
CTL=adaptive-fuzzy,adaptive-fuzzy-nussbaum,conventional,pd
S=examples/scenarios
policy_args=()
for p in $POLICIES; do policy_args+=(--policy "$p"); done

# 1. loss of effectiveness rho (1 = healthy, down to 0.05) x sensor deception amplitude
mas-envs sweep --scenario $S/robust-loss-deception.yaml \
  --axis "faults.gain[0].value=0.05:1:$N" --axis "attacks.sensor[0].amplitude=0:0.5:$N" \
  --controllers $CTL "${policy_args[@]}" --seeds "$SEEDS" --random-init \
  --diff "$DIFF" --out "$OUT/loss-deception"

# 2. constant actuator bias x bounded control-channel injection
mas-envs sweep --scenario $S/robust-bias-injection.yaml \
  --axis "faults.bias[0].value=0:10:$N" --axis "attacks.channel[0].amplitude=0:10:$N" \
  --controllers $CTL "${policy_args[@]}" --seeds "$SEEDS" --random-init \
  --diff "$DIFF" --out "$OUT/bias-injection"

# 3. leader-link DoS: duty cycle x mean attack length
mas-envs sweep --scenario $S/robust-dos.yaml \
  --axis "attacks.dos.duty_cycle=0.05:0.9:$N" --axis "attacks.dos.mean_duration=0.01:0.5:$N" \
  --controllers $CTL "${policy_args[@]}" --seeds "$SEEDS" --random-init \
  --diff "$DIFF" --out "$OUT/dos"
