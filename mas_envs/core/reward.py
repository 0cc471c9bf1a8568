"""Per-follower reward and divergence check of one control step (MODEL.md §8).

    r_i = -Δ·(w_e·min(e_i², 10⁶) + w_u·(u_i/u_max)² + w_du·(Δu_i/u_max)²) - P·[env diverged now]

on the TRUE tracking error ``e_i = y_i - y_r`` (see :class:`mas_envs.scenario.RewardConfig`).
An env diverges when any state leaves ``[-x_limit, x_limit]`` or is not finite.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def reward_kernel(
    x,
    y_r,
    u,
    u_prev,
    active,
    x_limit,
    u_max,
    dt,
    w_e,
    w_u,
    w_du,
    penalty,
    team,
    e_out,
    r_out,
    new_div,
):
    """Fill ``e_out``, ``r_out`` ``(E, N)`` and ``new_div`` ``(E,)`` (True where an active env
    diverged in this step). ``u_prev`` is the previous command divided by ``u_max``."""
    n_env, n_agents, m = x.shape
    for e in range(n_env):
        bad = False
        for i in range(n_agents):
            for k in range(m):
                v = x[e, i, k]
                if not (abs(v) <= x_limit):  # NaN fails too
                    bad = True
        new_div[e] = bad and active[e]
        mean = 0.0
        for i in range(n_agents):
            err = x[e, i, 0] - y_r[e]
            e_out[e, i] = err
            err2 = err * err
            if not (err2 <= 1e6):
                err2 = 1e6
            un = u[e, i] / u_max
            du = un - u_prev[e, i]
            r = -dt * (w_e * err2 + w_u * un * un + w_du * du * du)
            if new_div[e]:
                r -= penalty
            r_out[e, i] = r
            mean += r
        if team > 0.0:
            mean /= n_agents
            for i in range(n_agents):
                r_out[e, i] = (1.0 - team) * r_out[e, i] + team * mean


def step_reward(scenario, x, y_r, u, u_prev, active):
    """``(e_true, reward, newly_diverged)`` for one batched step."""
    rw = scenario.reward
    n_env, n_agents = u.shape
    e_out = np.empty((n_env, n_agents))
    r_out = np.empty((n_env, n_agents))
    new_div = np.empty(n_env, bool)
    reward_kernel(
        x, y_r, u, u_prev, active, scenario.x_limit, scenario.u_max, scenario.control_dt,
        rw.error_weight, rw.effort_weight, rw.rate_weight, rw.divergence_penalty, rw.team_weight,
        e_out, r_out, new_div,
    )  # fmt: skip
    return e_out, r_out, new_div
