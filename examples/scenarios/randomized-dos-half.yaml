# Training scenario of the robust residual policy examples/runs/robust-dos-half
# (docs/robustness.md §4): the `randomized` preset (random initial states; per episode and
# follower a random gain fault, bias and deception amplitude) with a leader-link DoS attack on
# the first 10 s of every episode. The residual learns to ride out a DoS, and the window the
# steady-state error is measured on (10-20 s) stays DoS-free, so it also learns the fine
# tracking that the band |e| <= 0.1 of the maps' success rule asks for. DoS in every whole
# episode (duty 0.3, mean 0.3 s) made the DoS map worse (0-2 %).
base: randomized
overrides:
  name: randomized-dos-half
  description: >-
    For robust residual training: the `randomized` preset with a leader-link DoS attack on
    the first 10 s of every episode (duty cycle 0.3, mean attack 0.3 s).
  attacks.dos: {duty_cycle: 0.3, mean_duration: 0.3, onset: 0.0, end: 10.0}
