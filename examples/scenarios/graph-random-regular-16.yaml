# Graph mode over 16 followers (docs/model.md §5.1): the `dos` preset (the paper's
# faults, DoS on every link with a 30 % duty cycle) on a random directed graph in which every
# follower receives from 3 others and sends to 3 others, drawn from graph.seed; followers 1
# and 2 hear the leader. Random initial states (the paper gives 4 followers' only).
base: dos
overrides:
  name: graph-random-regular-16
  description: >-
    The `dos` preset over 16 followers on a random 3-regular directed graph (seed 0), the
    leader pinned to followers 1 and 2, random initial states.
  n_agents: 16
  random_init: true
  graph.topology: random-regular
  graph.degree: 3
  graph.pinned: 2
  graph.seed: 0
