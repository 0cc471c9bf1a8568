"""Sensor deception evaluated (eq. 2.2): Γ_i and a_i of every env and follower from the rows
of :mod:`mas_envs.core.attacks`' sensor attacks, one compiled loop."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mas_envs.core.jit import JIT
from mas_envs.core.terms import (
    S_ADDITIVE,
    S_AMP,
    S_END,
    S_OFFSET,
    S_ONSET,
    S_PHASE,
    S_STATE_MASK,
    S_W1,
    S_W2,
)
from mas_envs.core.windowed import in_window_jit


@nb.njit(**JIT)
def sensor_kernel(rows, t, m, gamma, inj):
    n_env, n_agents, n_terms = rows.shape[0], rows.shape[1], rows.shape[2]
    for e in range(n_env):
        for i in range(n_agents):
            for k in range(m):
                gamma[e, i, k] = 0.0
                inj[e, i, k] = 0.0
            for q in range(n_terms):
                r = rows[e, i, q]
                # the one window rule (windowed.py)
                if not in_window_jit(r[S_ONSET], r[S_END], t[e]):
                    continue
                val = r[S_OFFSET]
                if r[S_AMP] != 0.0:
                    val += (
                        r[S_AMP] * math.sin(r[S_W1] * t[e] + r[S_PHASE]) * math.cos(r[S_W2] * t[e])
                    )
                mask = int(r[S_STATE_MASK])
                for k in range(m):
                    if mask < 0 or (mask >> k) & 1:
                        if r[S_ADDITIVE] > 0.5:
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
    sensor_kernel(rows, np.ascontiguousarray(t, dtype=float), m, gamma, inj)
    return gamma, inj
