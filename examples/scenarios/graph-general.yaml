# Training scenario of the graph-general policy (docs/experiments.md, "Graphs at scale"):
# `randomized-graph` (8 followers, the fault and deception ranges of `randomized`, 1-3 pinned,
# the followers relabelled at random) with one graph per episode drawn from five topologies,
# whose in-degrees span 1 to 7 (a ring; random 2- and 4-regular; Erdős–Rényi with p = 0.5
# and 0.9), and the local observation (docs/model.md §5.3), whose size does not depend on N.
base: randomized-graph
overrides:
  name: graph-general
  graph.observation: local
  graph.randomize.topologies:
  - topology: ring
  - topology: random-regular
    degree: 2
  - topology: random-regular
    degree: 4
  - topology: erdos-renyi
    p: 0.5
  - topology: erdos-renyi
    p: 0.9
