# Direction-aware PPO: a policy with memory (the last 8 decisions' observations, each with the
# action taken before it) trained on random and switching control directions
# (docs/experiments.md). Everything else: the PPO defaults.
algo: ppo
scenario: randomized-direction
frame_stack: 8
timesteps: 4000000
eval_scenario: direction-switch
