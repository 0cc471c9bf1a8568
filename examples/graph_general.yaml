# One shared PPO policy for graph mode on the local observation (docs/model.md §5.3): trained
# on random graphs of 8 followers, it runs on any N (docs/experiments.md, "Graphs at scale").
# Everything else: the PPO defaults.
algo: ppo
scenario: examples/scenarios/graph-general.yaml
eval_scenario: examples/scenarios/graph-ring-16.yaml
