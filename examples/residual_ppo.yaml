# Residual PPO: a learned correction (at most ±0.2·u_max) added to adaptive-fuzzy
# (docs/experiments.md). adaptive-fuzzy is unstable when held for 10 steps (its filters and
# gains assume a fast loop), so the residual decides every 5 control steps (0.05 s).
algo: ppo
scenario: randomized
residual: adaptive-fuzzy
residual_scale: 0.2
decision_interval: 5
timesteps: 2000000
