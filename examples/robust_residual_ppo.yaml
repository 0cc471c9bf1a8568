# Robust residual PPO (docs/robustness.md; committed as examples/runs/robust): a learned
# correction (at most ±0.2·u_max) added to adaptive-fuzzy, trained on the widened randomisation
# of examples/scenarios/robust-randomized-mild.yaml (deep loss of effectiveness, deception up to
# 0.5, a leader-link DoS in every episode). Same set-up as examples/residual_ppo.yaml otherwise
# (one decision per control step, rewards normalised), with 1 M decisions: trained on for 3 M,
# the same seed's evaluation (paper-fault-attack) peaked at 0.8-1.2 M (settling 0.72 s, SSE
# 0.070) and then drifted (4.2 s, 0.098 at 3 M).
algo: ppo
scenario: examples/scenarios/robust-randomized-mild.yaml
residual: adaptive-fuzzy
residual_scale: 0.2
decision_interval: 1
normalize_reward: true
n_epochs: 5
timesteps: 1000000
