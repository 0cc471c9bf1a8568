"""Per-follower reward and divergence check of one control step (docs/model.md §10).

    c_i = w_e·min(e_i², e_cap²) + w_u·(u_i/u_max)² + w_du·(Δu_i/u_max)²
    r_i = -Δ·c_i - [env diverged now]·(P + Δ·n_left·c_max),   c_max = w_e·e_cap² + w_u + 4·w_du

on the TRUE tracking error ``e_i = y_i - y_r`` (see :class:`mas_envs.scenario.RewardConfig`);
``n_left`` is the number of control steps the episode had left when it diverged. ``c_max``
bounds the per-step cost of every policy (``|u/u_max| <= 1``, ``|Δu/u_max| <= 2``), so the
divergence penalty is at least what the rest of the episode would have cost under any policy,
zero control included: ending an episode early never pays (no crash shortcut).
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
    steps,
    max_steps,
    x_limit,
    u_max,
    dt,
    w_e,
    w_u,
    w_du,
    err_cap2,
    penalty,
    team,
    e_out,
    r_out,
    new_div,
):
    """Fill ``e_out``, ``r_out`` ``(E, N)`` and ``new_div`` ``(E,)`` (True where an active env
    diverged in this step). ``u_prev`` is the previous command divided by ``u_max``; ``steps``
    the control steps taken after this one."""
    n_env, n_agents, m = x.shape
    c_max = w_e * err_cap2 + w_u + 4.0 * w_du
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
            if not (err2 <= err_cap2):  # NaN is capped too
                err2 = err_cap2
            un = u[e, i] / u_max
            du = un - u_prev[e, i]
            r = -dt * (w_e * err2 + w_u * un * un + w_du * du * du)
            if new_div[e]:
                r -= penalty + dt * max(max_steps - steps[e], 0) * c_max
            r_out[e, i] = r
            mean += r
        if team > 0.0:
            mean /= n_agents
            for i in range(n_agents):
                r_out[e, i] = (1.0 - team) * r_out[e, i] + team * mean


def step_reward(scenario, x, y_r, u, u_prev, active, steps):
    """``(e_true, reward, newly_diverged)`` for one batched step; ``steps`` ``(E,)`` counts the
    control steps taken including this one."""
    rw = scenario.reward
    n_env, n_agents = u.shape
    e_out = np.empty((n_env, n_agents))
    r_out = np.empty((n_env, n_agents))
    new_div = np.empty(n_env, bool)
    reward_kernel(
        x, y_r, u, u_prev, active, steps, scenario.max_steps, scenario.x_limit, scenario.u_max,
        scenario.control_dt, rw.error_weight, rw.effort_weight, rw.rate_weight, rw.error_cap**2,
        rw.divergence_penalty, rw.team_weight,
        e_out, r_out, new_div,
    )  # fmt: skip
    return e_out, r_out, new_div
