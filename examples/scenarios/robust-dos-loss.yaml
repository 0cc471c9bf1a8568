# Robustness map 3 (docs/robustness.md): graph mode (the `dos` preset's ring, leader pinned to
# follower 1) with DoS on every link (swept: attacks.dos.duty_cycle, mean attack 0.3 s) against a
# constant loss of effectiveness rho (swept: faults.gain[0].value); the paper's bias stays.
base: dos
overrides:
  name: robust-dos-loss
  description: Graph mode, DoS on every link (duty cycle swept) and a constant loss of effectiveness (swept).
  faults.gain: [{kind: loss, value: 1.0}]
