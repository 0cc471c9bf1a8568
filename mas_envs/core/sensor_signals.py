"""Sensor deception evaluated (eq. 2.2): Γ_i and a_i of every env and follower from the rows
of :mod:`mas_envs.core.attacks`' sensor attacks, one compiled loop."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mas_envs.core.jit import JIT
from mas_envs.core.windowed import in_window_jit


@nb.njit(**JIT)
def _sensor_kernel(rows, t, m, gamma, inj):
    n_env, n_agents, n_terms = rows.shape[0], rows.shape[1], rows.shape[2]
    for e in range(n_env):
        for i in range(n_agents):
            for k in range(m):
                gamma[e, i, k] = 0.0
                inj[e, i, k] = 0.0
            for q in range(n_terms):
                r = rows[e, i, q]
                if not in_window_jit(r[7], r[8], t[e]):  # the one window rule (windowed.py)
                    continue
                val = r[5]
                if r[1] != 0.0:
                    val += r[1] * math.sin(r[2] * t[e] + r[3]) * math.cos(r[4] * t[e])
                mask = int(r[6])
                for k in range(m):
                    if mask < 0 or (mask >> k) & 1:
                        if r[0] > 0.5:
                            inj[e, i, k] += val
                        else:
                            gamma[e, i, k] += val


def sensor_signals(rows: np.ndarray, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Γ and a, each ``(E, N, m)``, from sensor rows ``(E, N, K, 9)`` at times ``t`` ``(E,)``
    (eq. 2.2): ``Γ = Σ_mult amp·sin(w1 t + phase)·cos(w2 t)``, ``a = Σ_add offset + amp·sin(w1 t + phase)``
    over the terms active at ``t`` and covering the state."""
    n_env, n_agents = rows.shape[:2]
    gamma = np.empty((n_env, n_agents, m))
    inj = np.empty((n_env, n_agents, m))
    _sensor_kernel(rows, np.ascontiguousarray(t, dtype=float), m, gamma, inj)
    return gamma, inj
