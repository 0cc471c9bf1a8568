# A training scenario tried for the robust policies (docs/robustness.md): the `randomized`
# preset's domain randomisation widened to cover the three robustness maps and beyond, drawn
# per episode and follower: a constant loss of effectiveness rho in [0.05, 1] times the paper's
# sinusoidal gain distortion (amplitude in [0, 0.4]), a constant bias in [-10, 10] plus a
# sinusoidal one (amplitude in [0, 0.4]), a bounded control-channel injection of amplitude in
# [0, 10], the paper's sensor deception on 10-18 s with amplitude in [0, 0.5], and a DoS attack
# on the leader link (duty cycle 0.4, mean attack 0.25 s) in every episode. Kept as the
# measured negative result of docs/negative-results/learning.md, "Training for robustness": a
# memoryless residual trained on it learned an average correction and lost to its base law.
base: randomized
overrides:
  name: robust-randomized
  description: >-
    For robust RL training: rho = loss in [0.05, 1] x (1 + a sin(x_1 + i t)), a in [0, 0.4];
    bias in [-10, 10] plus 0.4-bounded sinusoid; control-channel injection amplitude in [0, 10];
    sensor deception amplitude in [0, 0.5] on 10-18 s; leader-link DoS (duty 0.4, mean 0.25 s).
  faults.gain:
    - {kind: loss, value: 1.0, randomize: {value: [0.05, 1.0]}}
    - {kind: sinusoidal, base: 1.0, amplitude: 0.3, randomize: {amplitude: [0.0, 0.4]}}
  faults.bias:
    - {kind: constant, value: 0.0, randomize: {value: [-10.0, 10.0]}}
    - {kind: sinusoidal, amplitude: 0.15, randomize: {amplitude: [0.0, 0.4]}}
  attacks.channel:
    - {kind: injection, amplitude: 0.0, randomize: {amplitude: [0.0, 10.0]}}
  attacks.sensor:
    - {kind: multiplicative, amplitude: 0.1, onset: 10.0, end: 18.0, randomize: {amplitude: [0.0, 0.5]}}
  attacks.dos: {duty_cycle: 0.4, mean_duration: 0.25}
