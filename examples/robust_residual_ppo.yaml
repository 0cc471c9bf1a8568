# Robust residual PPO (docs/robustness.md): a learned correction (at most ±0.3·u_max) added to
# adaptive-fuzzy, trained on the widened randomisation of examples/scenarios/robust-randomized.yaml
# (deep loss of effectiveness, large biases, control-channel injection, deception, DoS).
# Same set-up as examples/residual_ppo.yaml otherwise: one decision per control step, rewards
# normalised.
algo: ppo
scenario: examples/scenarios/robust-randomized.yaml
residual: adaptive-fuzzy
residual_scale: 0.3
decision_interval: 1
normalize_reward: true
n_epochs: 5
timesteps: 5000000
