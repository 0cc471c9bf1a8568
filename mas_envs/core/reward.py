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

from typing import NamedTuple

import numba as nb
import numpy as np

from mas_envs.core.jit import JIT


class RewardParams(NamedTuple):
    """The scalars of the reward (built once per core from the scenario)."""

    x_limit: float
    u_max: float
    dt: float
    w_e: float
    w_u: float
    w_du: float
    err_cap2: float
    penalty: float
    team: float
    max_steps: int


def reward_params(scenario) -> RewardParams:
    rw = scenario.reward
    return RewardParams(
        float(scenario.x_limit), float(scenario.u_max), float(scenario.control_dt),
        float(rw.error_weight), float(rw.effort_weight), float(rw.rate_weight),
        float(rw.error_cap) ** 2, float(rw.divergence_penalty), float(rw.team_weight),
        int(scenario.max_steps),
    )  # fmt: skip


@nb.njit(**JIT)
def reward_kernel(x, y_r, u, u_prev, active, steps, rp, e_out, r_out, new_div):
    """Fill ``e_out``, ``r_out`` ``(E, N)`` and ``new_div`` ``(E,)`` (True where an active env
    diverged in this step). ``u_prev`` is the previous command divided by ``u_max``; ``steps``
    the control steps taken after this one; ``rp`` the :class:`RewardParams`."""
    n_env, n_agents, m = x.shape
    dt = rp.dt
    c_max = rp.w_e * rp.err_cap2 + rp.w_u + 4.0 * rp.w_du
    for e in range(n_env):
        bad = False
        for i in range(n_agents):
            for k in range(m):
                v = x[e, i, k]
                if not (abs(v) <= rp.x_limit):  # NaN fails too
                    bad = True
        new_div[e] = bad and active[e]
        mean = 0.0
        for i in range(n_agents):
            err = x[e, i, 0] - y_r[e]
            e_out[e, i] = err
            err2 = err * err
            if not (err2 <= rp.err_cap2):  # NaN is capped too
                err2 = rp.err_cap2
            un = u[e, i] / rp.u_max
            du = un - u_prev[e, i]
            r = -dt * (rp.w_e * err2 + rp.w_u * un * un + rp.w_du * du * du)
            if new_div[e]:
                r -= rp.penalty + dt * max(rp.max_steps - steps[e], 0) * c_max
            r_out[e, i] = r
            mean += r
        if rp.team > 0.0:
            mean /= n_agents
            for i in range(n_agents):
                r_out[e, i] = (1.0 - rp.team) * r_out[e, i] + rp.team * mean


def step_reward(rp: RewardParams, x, y_r, u, u_prev, active, steps):
    """``(e_true, reward, newly_diverged)`` for one batched step; ``steps`` ``(E,)`` counts the
    control steps taken including this one."""
    n_env, n_agents = u.shape
    e_out = np.empty((n_env, n_agents))
    r_out = np.empty((n_env, n_agents))
    new_div = np.empty(n_env, bool)
    reward_kernel(x, y_r, u, u_prev, active, steps, rp, e_out, r_out, new_div)
    return e_out, r_out, new_div
