# PPO for graph mode (each follower sees only its neighbours and, if pinned, the leader; links
# under DoS): the `dos` preset's observation layout differs from global mode, so it needs a
# policy of its own (docs/experiments.md). Everything else: the PPO defaults.
algo: ppo
scenario: examples/scenarios/randomized-graph.yaml
eval_scenario: dos
