# TD3 (without the sliding term) with potential-based shaping of its training reward on the
# sliding variable: Φ = −w·min((ė + λ·e)², e_cap²), w = 1, λ = 5 1/s, 160 k decisions.
#   python research/shaping.py research/td3_shaped.yaml --weight 1 --rate 5 --out runs/shaped
# Five seeds: SSE on paper-fault-attack 0.499, 1.449, 0.425, 0.603, 0.425 (median 0.50, worst
# 1.45) in 82-174 s each, against plain TD3's (800 k decisions) median 0.71 and worst 0.99 in
# 416-535 s; the target is 0.10 (docs/negative-results/learning.md).
algo: td3
timesteps: 160000
eval_freq: 40000
