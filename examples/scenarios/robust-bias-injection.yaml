# Robustness map 2 (docs/robustness.md): the paper's sinusoidal gain fault with a constant
# actuator bias zeta (swept: faults.bias[0].value) and a bounded false-data injection on the
# control channel, Omega = A sin(t + x_1) (swept: attacks.channel[0].amplitude), no sensor attack.
base: paper-fault-attack
overrides:
  name: robust-bias-injection
  description: The paper's gain fault, a constant bias (swept) and a control-channel injection (swept).
  faults.bias: [{kind: constant, value: 0.0}]
  attacks.sensor: []
  attacks.channel: [{kind: injection, amplitude: 0.0}]
