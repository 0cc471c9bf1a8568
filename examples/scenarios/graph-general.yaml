# Training scenario of the graph-general policy (docs/experiments.md): `randomized-graph`
# (8 followers, one random ring / 2-regular / Erdős–Rényi graph per episode, 1-3 pinned) with
# the local observation (docs/model.md §5.3), whose size does not depend on N.
base: randomized-graph
overrides:
  graph.observation: local
