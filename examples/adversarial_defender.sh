#!/usr/bin/env bash
# Five training seeds of examples/adversarial_defender.yaml, then a fresh attacker (budget full,
# a seed no training used) against each, against adaptive-fuzzy and against the base law alone
# (adaptive-fuzzy-predictive); resumable (re-run it).
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1
for s in 0 1 2 3 4; do
  run=runs/adversarial-defender-s$s
  if [ -f "$run/adversary.json" ]; then
    mas-envs train --resume "$run" --no-progress
  else
    mas-envs train --config examples/adversarial_defender.yaml --seed "$s" --out "$run" --no-progress
  fi
  mas-envs attack --defender "$run" --budget full --seed 101 --out "results/fresh-attack/s$s" --no-progress
done
for law in adaptive-fuzzy adaptive-fuzzy-predictive; do
  mas-envs attack --defender $law --budget full --seed 101 --out results/fresh-attack/$law --no-progress
done
mas-envs benchmark --controllers adaptive-fuzzy,adaptive-fuzzy-predictive \
  --policy adversarial-defender=runs/adversarial-defender-s0,runs/adversarial-defender-s1,runs/adversarial-defender-s2,runs/adversarial-defender-s3,runs/adversarial-defender-s4 \
  --graded --out results/bench-adv --no-progress
python examples/adversarial_defender_report.py
