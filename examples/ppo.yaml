# Plain PPO, shared policy over every follower (docs/experiments.md)
algo: ppo
scenario: randomized
n_envs: 32
normalize_reward: false
learning_rate: 0.0003
gamma: 0.99
n_steps: 128
batch_size: 2048
n_epochs: 10
eval_freq: 250000
checkpoint_freq: 1000000
time_budget_s: 840
