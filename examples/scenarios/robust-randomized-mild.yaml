# Training scenario for the robust residual policy (docs/robustness.md): the `randomized`
# preset widened where adaptive-fuzzy needs help, and nowhere else. Per episode and follower:
# a constant loss of effectiveness rho in [0.05, 1] times the randomized preset's sinusoidal
# gain fault, its sinusoidal bias, sensor deception on 10-18 s with amplitude in [0, 0.5], and
# in every episode a leader-link DoS attack (duty cycle 0.3, mean attack 0.3 s). No large bias
# and no control-channel injection: the base law compensates those, and a memoryless residual
# trained on them (examples/scenarios/robust-randomized.yaml) learned an average correction
# that hurt where they were absent (docs/robustness.md).
base: randomized
overrides:
  name: robust-randomized-mild
  description: >-
    For robust residual training: `randomized` with an extra constant loss of effectiveness
    rho in [0.05, 1], deception amplitude in [0, 0.5] on 10-18 s and a leader-link DoS (duty
    0.3, mean 0.3 s).
  faults.gain:
    - {kind: loss, value: 1.0, randomize: {value: [0.05, 1.0]}}
    - {kind: sinusoidal, randomize: {base: [0.5, 1.2], amplitude: [0.0, 0.4]}}
  attacks.sensor:
    - {kind: multiplicative, amplitude: 0.1, onset: 10.0, end: 18.0, randomize: {amplitude: [0.0, 0.5]}}
  attacks.dos: {duty_cycle: 0.3, mean_duration: 0.3}
