# Direction-aware residual PPO (docs/negative-results/learning.md, "An unknown or switching
# control direction"): a learned correction (at most ±0.2·u_max) added to
# adaptive-fuzzy-nussbaum (the Nussbaum-gain law for an unknown control direction),
# trained on `randomized-direction` (d = ±1 per episode and follower, flipping once with
# probability 0.5). One decision per control step, rewards normalised, as for residual PPO.
algo: ppo
scenario: randomized-direction
residual: adaptive-fuzzy-nussbaum
residual_scale: 0.2
decision_interval: 1
normalize_reward: true
n_epochs: 5
timesteps: 3000000
