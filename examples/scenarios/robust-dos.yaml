# Robustness map 3 (docs/robustness.md): the paper's faults (sinusoidal gain, bias) without its
# sensor deception, plus a DoS attack on the leader link of every follower (global mode: a
# follower holds the last leader signal it received). Swept: the duty cycle
# (attacks.dos.duty_cycle, share of time under attack) and the mean length of one attack
# (attacks.dos.mean_duration, seconds).
base: paper-fault-attack
overrides:
  name: robust-dos
  description: The paper's faults and a leader-link DoS attack (duty cycle and mean attack length swept).
  attacks.sensor: []
  attacks.dos: {duty_cycle: 0.3, mean_duration: 0.3}
