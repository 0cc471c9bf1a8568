# Direction-aware recurrent PPO (docs/negative-results/learning.md, "An unknown or switching
# control direction"): sb3-contrib RecurrentPPO, an LSTM of 64 units before the 64x64 layers,
# trained on `randomized-direction` (d = ±1 per episode and follower, flipping once with
# probability 0.5) and evaluated during training on `direction-switch`. `mas-envs compare
# --policy DIR` carries the LSTM state per env and follower and resets it with the episode.
algo: recurrent-ppo
scenario: randomized-direction
lstm_hidden_size: 64
eval_scenario: direction-switch
timesteps: 4000000
