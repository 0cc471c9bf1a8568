# Robust plain PPO (docs/robustness.md): the project's PPO defaults on the widened randomisation
# of examples/scenarios/robust-randomized.yaml, with a longer budget for the wider task.
algo: ppo
scenario: examples/scenarios/robust-randomized.yaml
timesteps: 5000000
