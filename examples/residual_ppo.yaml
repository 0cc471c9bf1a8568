# Residual PPO: a learned correction added to adaptive-fuzzy (docs/experiments.md)
algo: ppo
scenario: randomized
residual: adaptive-fuzzy
residual_scale: 0.2
n_envs: 32
normalize_reward: true
learning_rate: 0.0003
n_steps: 128
batch_size: 2048
n_epochs: 5
eval_freq: 250000
checkpoint_freq: 1000000
time_budget_s: 840
