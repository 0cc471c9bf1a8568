# Robust residual PPO, DoS on half of each episode (docs/robustness.md §4; committed as
# examples/runs/robust-dos-half): a learned correction (at most ±0.2·u_max) added to
# adaptive-fuzzy, trained on examples/scenarios/randomized-dos-half.yaml for 2 M decisions.
# Same set-up as examples/residual_ppo.yaml otherwise (one decision per control step, rewards
# normalised).
algo: ppo
scenario: examples/scenarios/randomized-dos-half.yaml
residual: adaptive-fuzzy
residual_scale: 0.2
decision_interval: 1
normalize_reward: true
n_epochs: 5
timesteps: 2000000
