#!/usr/bin/env bash
# The RL experiment of docs/experiments.md, end to end (about 45 min on 2 cores).
set -euo pipefail
mas-envs train --config examples/residual_ppo.yaml --timesteps 2000000 --seed 0 --out runs/residual-ppo --no-progress
mas-envs train --config examples/ppo.yaml --timesteps 5000000 --seed 0 --out runs/ppo --no-progress
mas-envs train --config examples/sac.yaml --timesteps 1000000 --seed 0 --out runs/sac --no-progress
mas-envs compare --random-init --seeds 10 \
  --scenario paper-nominal --scenario paper-fault-attack --scenario severe-fault --scenario reversed-direction \
  --controllers adaptive-fuzzy,conventional,pd \
  --policy runs/ppo --policy runs/sac --policy runs/residual-ppo \
  --out results/experiment --no-progress
