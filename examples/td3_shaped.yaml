# TD3 with potential-based shaping of its training reward on the sliding variable
# (training/shaping.py; docs/experiments.md, "SAC and TD3: diagnosis", thirteenth session):
# Φ = −w·min((ė + λ·e)², e_cap²) with w = 1, λ = 5 1/s, and a fifth of TD3's default budget.
# Five runs of this file (mas-envs train --config examples/td3_shaped.yaml --seed S, S = 0..4):
# SSE on paper-fault-attack 0.499, 1.449, 0.425, 0.603, 0.425 (median 0.50, worst 1.45) in
# 82-174 s each, against the 800 k defaults' median 0.71 and worst 0.99 in 416-535 s. It does
# not reach the target (0.10). Since the fourteenth session TD3's defaults (the sliding term in
# the actor's loss, 100 k decisions) track (docs/experiments.md); this file keeps the thirteenth
# session's set-up, without the sliding term, so that its runs can be repeated.
algo: td3
sliding_weight: 0.0
shaping_weight: 1.0
shaping_rate: 5.0
timesteps: 160000
eval_freq: 40000
