# Training scenario for graph-mode policies (docs/experiments.md)
name: randomized-graph
description: 'For RL training in graph mode: `randomized` with the `dos` preset''s
  ring graph (leader pinned to follower 1) and DoS on every link with a 30 % duty
  cycle (mean attack 0.3 s).'
n_agents: 4
control_dt: 0.01
sim_dt: 0.001
duration: 20.0
integrator: rk4
u_max: 50.0
x_limit: 20.0
random_init: true
initial_state:
  values:
  - - 0.8
    - 0.0
  - - -0.6
    - 0.0
  - - 0.3
    - 0.0
  - - -1.0
    - 0.0
  low:
  - -1.0
  - -0.5
  high:
  - 1.0
  - 0.5
plant:
  order: 2
  f:
  - - kind: x_sin
      coef: 1.0
      freq: 3.0
      input: 1
  - - kind: x_cos
      coef: 1.0
      freq: 1.0
      input: 2
  heterogeneous: []
  disturbances: []
reference:
  kind: cosine
  amplitude: 0.5
  freq: 0.5
  phase: 0.0
  offset: 0.0
  amplitudes:
  - 0.5
  - 0.2
  freqs:
  - 0.5
  - 1.3
  phases:
  - 0.0
  - 0.0
  step_time: 1.0
graph:
  mode: graph
  adjacency: []
  pinning: []
faults:
  gain:
  - kind: sinusoidal
    agents: []
    onset: 0.0
    end: .inf
    randomize:
      base:
      - 0.5
      - 1.2
      amplitude:
      - 0.0
      - 0.4
    base: 1.0
    amplitude: 0.3
    state_coef: 1.0
    freq: 1.0
    phase: 0.0
    freq_scales_with_agent: true
  bias:
  - kind: sinusoidal
    agents: []
    onset: 0.0
    end: .inf
    randomize:
      amplitude:
      - 0.0
      - 0.4
      offset:
      - -0.3
      - 0.3
    amplitude: 0.15
    freq: 1.5
    phase: 0.0
    offset: 0.0
attacks:
  sensor:
  - kind: multiplicative
    agents: []
    onset: 10.0
    end: 18.0
    randomize:
      amplitude:
      - 0.0
      - 0.3
    amplitude: 0.1
    w1: 1.0
    phase: 0.0
    w2: 2.0
    states: []
  channel: []
  dos:
    duty_cycle: 0.3
    mean_duration: 0.3
    intervals: []
    links: []
    per_link: false
    onset: 0.0
    end: .inf
reward:
  error_weight: 1.0
  effort_weight: 0.01
  rate_weight: 0.5
  divergence_penalty: 10.0
  team_weight: 0.0
  error_cap: 5.0
