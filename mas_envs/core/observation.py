"""The per-follower observation: its layout (name -> slice) and its assembly.

What an agent observes is what a controller may use (docs/model.md §6: controllers act on the measured signals only): its own
measured — possibly deceived — states, the reference signals it receives, its measured
tracking error, the previous command, and in ``graph`` mode what it received from its
neighbours. Never the true state, never the true fault or attack values.
"""

from __future__ import annotations

import numpy as np


def observation_layout(n_agents: int, m: int, mode: str) -> dict[str, slice]:
    """Ordered name -> slice of the flat float32 observation vector.

    ``time`` (s), ``x_measured`` (m), ``ref`` (m+1: received y_r, ẏ_r, …, y_r^(m); zero for an
    unpinned follower in graph mode), ``error_measured`` (x̄_i1 - y_r, or ε_i in graph mode),
    ``u_prev`` (previous command / u_max), and in graph mode ``neighbour_states`` (N·m: the
    x̄_j received from each follower j, row-major, zero where a_ij = 0), ``neighbour_weights``
    (N: a_ij), ``leader_weight`` (b_i) and ``link_fresh`` (N+1: 1 where the link delivered
    this step, leader first).
    """
    sizes = [("time", 1), ("x_measured", m), ("ref", m + 1), ("error_measured", 1), ("u_prev", 1)]
    if mode == "graph":
        sizes += [
            ("neighbour_states", n_agents * m),
            ("neighbour_weights", n_agents),
            ("leader_weight", 1),
            ("link_fresh", n_agents + 1),
        ]
    layout, start = {}, 0
    for name, size in sizes:
        layout[name] = slice(start, start + size)
        start += size
    return layout


def observation_size(layout: dict[str, slice]) -> int:
    return max(s.stop for s in layout.values())


def field(obs: np.ndarray, layout: dict[str, slice], name: str) -> np.ndarray:
    """``obs[..., layout[name]]`` with a clear error for an unknown name."""
    if name not in layout:
        raise KeyError(f"observation has no field {name!r}; fields: {', '.join(layout)}")
    return obs[..., layout[name]]
