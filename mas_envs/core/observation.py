"""The per-follower observation: its layout (name -> slice) and its assembly.

What an agent observes is what a controller may use (docs/model.md §6: controllers act on the measured signals only): its own
measured — possibly deceived — states, the reference signals it receives, its measured
tracking error, the previous command, and in ``graph`` mode what it received from its
neighbours. Never the true state, never the true fault or attack values.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from mas_envs.core.jit import JIT, JIT_INLINE

#: observations (and the measured states they carry) stay finite even after divergence
OBS_CLIP = 1e6


def observation_layout(
    n_agents: int, m: int, mode: str, graph_observation: str = "dense"
) -> dict[str, slice]:
    """Ordered name -> slice of the flat float32 observation vector.

    ``time`` (s), ``x_measured`` (m), ``ref`` (m+1: received y_r, ẏ_r, …, y_r^(m); zero for an
    unpinned follower in graph mode), ``error_measured`` (x̄_i1 - y_r, or ε_i in graph mode),
    ``u_prev`` (previous command / u_max). Graph mode appends, with ``graph_observation``:

    * ``dense`` (sized by N): ``neighbour_states`` (N·m: the x̄_j received from each follower
      j, row-major, zero where no link from j has delivered since the reset; a link absent from
      the graph in force holds its last value, docs/model.md §5.2), ``neighbour_weights`` (N:
      a_ij of the graph in force), ``leader_weight`` (b_i) and ``link_fresh`` (N+1: 1 where
      the link delivered this step, leader first);
    * ``local`` (the same size whatever N is; without ``time``: the leader's trajectory reaches
      a follower only through the network, docs/model.md §5.3): ``neighbour_mean`` (m: Σ_j a_ij x̄_j / Σ_j a_ij
      over the values held from the in-neighbours, 0 without one), ``in_degree`` (Σ_j a_ij),
      ``leader_weight`` (b_i), ``leader_fresh`` (1 where the leader link delivered this step)
      and ``neighbour_fresh`` (the share of in-neighbour links that delivered this step, 1
      without one).
    """
    sizes = [("time", 1), ("x_measured", m), ("ref", m + 1), ("error_measured", 1), ("u_prev", 1)]
    if mode == "graph" and graph_observation == "dense":
        sizes += [
            ("neighbour_states", n_agents * m),
            ("neighbour_weights", n_agents),
            ("leader_weight", 1),
            ("link_fresh", n_agents + 1),
        ]
    elif mode == "graph":
        sizes = sizes[1:] + [
            ("neighbour_mean", m),
            ("in_degree", 1),
            ("leader_weight", 1),
            ("leader_fresh", 1),
            ("neighbour_fresh", 1),
        ]
    layout, start = {}, 0
    for name, size in sizes:
        layout[name] = slice(start, start + size)
        start += size
    return layout


def observation_size(layout: dict[str, slice]) -> int:
    return max(s.stop for s in layout.values())


def observation_field(obs: np.ndarray, layout: dict[str, slice], name: str) -> np.ndarray:
    """``obs[..., layout[name]]`` with a clear error for an unknown name."""
    if name not in layout:
        raise KeyError(f"observation has no field {name!r}; fields: {', '.join(layout)}")
    return obs[..., layout[name]]


@nb.njit(**JIT_INLINE)
def bounded(v):
    """``v`` clipped to ``±OBS_CLIP`` (NaN kept: the float32 clip of the numpy path)."""
    if v > OBS_CLIP:
        return OBS_CLIP
    if v < -OBS_CLIP:
        return -OBS_CLIP
    return v


@nb.njit(**JIT_INLINE)
def sanitized(v):
    """A true state as the sensor sees it: NaN -> 0, clipped to ``±OBS_CLIP`` (a diverged env's
    observations stay finite)."""
    return 0.0 if v != v else bounded(v)


@nb.njit(**JIT)
def assemble_global(x, t, leader, u_prev, gamma, inj, has_sensor, offsets, obs):
    """The ``global``-mode observation in one pass (docs/model.md §5-6): measured states
    ``x̄ = (1 + Γ)·x + a`` (eq. 2.2, ``x`` sanitised), the received ``leader`` signal
    ``(E, N, m+1)``, the measured error ``x̄_1 - ŷ_r``, time and ``u_prev``; ``offsets`` the
    layout's starts of (time, x_measured, ref, error_measured, u_prev)."""
    n_env, n_agents, m = x.shape
    o_t, o_x, o_ref, o_err, o_u = offsets[0], offsets[1], offsets[2], offsets[3], offsets[4]
    for e in range(n_env):
        te = bounded(t[e])
        for i in range(n_agents):
            obs[e, i, o_t] = te
            x1 = 0.0
            for k in range(m):
                v = sanitized(x[e, i, k])
                if has_sensor:
                    v = (1.0 + gamma[e, i, k]) * v + inj[e, i, k]
                if k == 0:
                    x1 = v
                obs[e, i, o_x + k] = bounded(v)
            for k in range(m + 1):
                obs[e, i, o_ref + k] = bounded(leader[e, i, k])
            obs[e, i, o_err] = bounded(x1 - leader[e, i, 0])
            obs[e, i, o_u] = bounded(u_prev[e, i])
