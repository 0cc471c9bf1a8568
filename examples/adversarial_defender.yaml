# A residual PPO defender on adaptive-fuzzy-predictive (the paper's law tracking a predicted
# leader while the leader's link is down, controllers/reference_predictor.py) plus a learned
# correction of at most ±0.2·u_max, trained against attackers that keep learning within the
# `full` budget: 4 rounds, each 400 k agent-steps of the attacker against the current defender,
# then 500 k of the defender against that attacker, which attacks half of the 32 envs
# (training/adversarial.py; results in docs/adversary.md).
algo: ppo
scenario: randomized
residual: adaptive-fuzzy-predictive
residual_scale: 0.2
decision_interval: 1
normalize_reward: true
n_epochs: 5
timesteps: 2000000
adversary: full
adversary_rounds: 4
adversary_timesteps: 400000
attacked_share: 0.5
