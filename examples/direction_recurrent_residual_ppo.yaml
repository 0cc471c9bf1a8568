# Direction-aware recurrent residual (docs/negative-results/learning.md, "An unknown or
# switching control direction"): sb3-contrib RecurrentPPO (an LSTM of 64 units) learning a
# correction of at most ±0.2·u_max on adaptive-fuzzy-nussbaum, trained on
# `randomized-direction` (d = ±1 per episode and follower, flipping once with probability 0.5),
# one decision per control step, evaluated during training on `direction-switch`. The measured
# run stopped at its 25-minute time budget (2.16 M decisions on one thread beside another
# job); without one it runs 3 M decisions.
algo: recurrent-ppo
scenario: randomized-direction
residual: adaptive-fuzzy-nussbaum
residual_scale: 0.2
decision_interval: 1
normalize_reward: true
n_epochs: 5
lstm_hidden_size: 64
eval_scenario: direction-switch
timesteps: 3000000
time_budget_s: 1500
