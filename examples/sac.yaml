# SAC, shared policy over every follower (docs/experiments.md)
algo: sac
scenario: randomized
n_envs: 8
normalize_reward: false
learning_rate: 0.0003
batch_size: 256
gradient_steps: 4
learning_starts: 5000
eval_freq: 100000
checkpoint_freq: 1000000
time_budget_s: 840
