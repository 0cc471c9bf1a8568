# `paper-fault-attack` (the paper's faults and deception) in graph mode on a directed ring of
# 16 followers, the leader pinned to follower 1, random start states, local observation
# (docs/model.md §5.3): a graph the graph-general policy never trains on.
base: paper-fault-attack
overrides:
  name: graph-ring-16
  n_agents: 16
  random_init: true
  graph.mode: graph
  graph.topology: ring
  graph.observation: local
