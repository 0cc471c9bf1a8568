# `randomized-direction` with severe-fault-like faults drawn per episode and follower: an
# abrupt loss of effectiveness rho in [0.3, 1] at a time in [0, 10] s and a constant bias in
# [-0.6, 0.6] from a time in [0, 12] s, on top of the preset's sinusoidal gain and bias faults.
base: randomized-direction
overrides:
  name: randomized-direction-severe
  description: >-
    randomized-direction plus an abrupt loss of effectiveness rho in [0.3, 1] (onset in
    [0, 10] s) and a constant bias in [-0.6, 0.6] (onset in [0, 12] s) per episode and follower.
  faults.gain:
    - {kind: loss, value: 1.0, onset: 5.0, randomize: {value: [0.3, 1.0], onset: [0.0, 10.0]}}
    - {kind: sinusoidal, randomize: {base: [0.5, 1.2], amplitude: [0.0, 0.4]}}
  faults.bias:
    - {kind: constant, value: 0.0, onset: 8.0, randomize: {value: [-0.6, 0.6], onset: [0.0, 12.0]}}
    - {kind: sinusoidal, randomize: {amplitude: [0.0, 0.4], offset: [-0.3, 0.3]}}
