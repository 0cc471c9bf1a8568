# Robust residual PPO with memory (docs/robustness.md §4; committed as
# examples/runs/robust-dos-half-memory): examples/robust_dos_half_residual_ppo.yaml — a learned
# correction (at most ±0.2·u_max) added to adaptive-fuzzy, trained on
# examples/scenarios/randomized-dos-half.yaml (the `randomized` preset plus a leader-link DoS on
# the first 10 s of every episode) for 2 M decisions — with a frame stack of 4: the policy sees
# its last 4 observations, so it can tell a held (stale) leader signal from a moving one.
algo: ppo
scenario: examples/scenarios/randomized-dos-half.yaml
residual: adaptive-fuzzy
residual_scale: 0.2
decision_interval: 1
normalize_reward: true
n_epochs: 5
timesteps: 2000000
frame_stack: 4
