# Residual PPO: a learned correction (at most ±0.2·u_max) added to adaptive-fuzzy
# (docs/experiments.md). The residual decides at the controller's own rate (every control
# step): held for 5 steps, adaptive-fuzzy plus a correction chattered (control effort > 100,
# SSE 0.3) — the base law's filters and gains assume a fast loop. At one decision per 10 ms a
# single correction barely moves the return, so the rewards are normalised (VecNormalize).
algo: ppo
scenario: randomized
residual: adaptive-fuzzy
residual_scale: 0.2
decision_interval: 1
normalize_reward: true
n_epochs: 5
timesteps: 2000000
