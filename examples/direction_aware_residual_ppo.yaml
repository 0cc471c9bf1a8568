# Direction-aware learned control (docs/experiments.md, "Direction-aware"): sb3-contrib
# RecurrentPPO (an LSTM of 64 units) learning a correction of at most ±0.2·u_max on
# adaptive-fuzzy-nussbaum, trained on `randomized-direction` (d = ±1 per episode and follower,
# flipping once with probability 0.5), one decision per control step, evaluated during
# training on `direction-switch`. The correction is gated by the law's direction margin: it
# fades out as the law's κ comes within 0.45 of a sign change of N(κ) and is off within 0.25,
# so it does not act while κ is near one (the ungated run drives κ across one and diverges;
# the law can still cross on its own, docs/experiments.md). Stops at its
# 25-minute time budget (2.0–2.4 M decisions on one thread beside another job; the committed
# run made 2,375,808).
algo: recurrent-ppo
scenario: randomized-direction
residual: adaptive-fuzzy-nussbaum
residual_scale: 0.2
residual_gate: [0.25, 0.45]
decision_interval: 1
normalize_reward: true
n_epochs: 5
lstm_hidden_size: 64
eval_scenario: direction-switch
timesteps: 3000000
time_budget_s: 1500
