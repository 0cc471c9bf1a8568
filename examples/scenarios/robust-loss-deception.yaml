# Robustness map 1 (docs/robustness.md): the paper's example with its sinusoidal gain fault
# replaced by a constant loss of effectiveness rho (swept: faults.gain[0].value, 1 = healthy)
# against the paper's sensor deception Gamma = A sin(t) cos(2t) on 10-18 s (swept:
# attacks.sensor[0].amplitude). The paper's bias fault 0.15 cos(1.5 t) stays.
base: paper-fault-attack
overrides:
  name: robust-loss-deception
  description: Constant loss of effectiveness rho from t = 0 with the paper's bias and sensor deception (amplitude swept).
  faults.gain: [{kind: loss, value: 1.0}]
