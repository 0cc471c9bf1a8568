"""The rest of one control step after the integration, in one compiled pass.

After the plant has moved (docs/model.md §2 step 6), a step advances the clock, reads the
leader's signal on the control grid, scores the step (§10: reward and divergence on the true
states), stores the command as ``u_prev`` and, in ``global`` mode, delivers the leader's signal
(§4: a DoS attack holds the last value), evaluates the sensor deception (eq. 2.2) and assembles
the observation (§2 steps 1-2 of the next step). :meth:`mas_envs.BatchedCore.step` is this one
call after the kernel: at E = 1 the dozen numpy calls it replaces cost about three times the
integration itself. It calls the same compiled functions in the same order as those calls, so
the bits are the same (``tests/test_step_tail.py``).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba.extending import register_jitable

from mas_envs.core.jit import JIT
from mas_envs.core.observation import assemble_global
from mas_envs.core.reward import RewardParams, reward_kernel
from mas_envs.core.sensor_signals import sensor_kernel


@register_jitable
def tail_buffers(n_env, n_agents, m, obs_dim, assemble):
    """The arrays :func:`step_tail` fills, fresh: ``(obs, e_true, reward, t, truncated, active,
    u_prev_new, ref, gamma, inj)``; ``obs``, ``gamma`` and ``inj`` are empty without
    ``assemble``. Plain numpy from Python, compiled inside a compiled caller (``held_steps``):
    the caller allocates, because an array a compiled function returns costs about 1 µs to
    hand back to Python, against 0.3 µs to allocate and pass (10 arrays per step at E = 1)."""
    k_s = n_env if assemble else 0
    return (
        np.empty((k_s, n_agents, obs_dim), np.float32), np.empty((n_env, n_agents)),
        np.empty((n_env, n_agents)), np.empty(n_env), np.empty(n_env, np.bool_),
        np.empty(n_env, np.bool_), np.empty((n_env, n_agents)), np.empty((n_env, m + 1)),
        np.zeros((k_s, n_agents, m)), np.zeros((k_s, n_agents, m)),
    )  # fmt: skip


@nb.njit(**JIT)
def step_tail(x, u, live, advance, steps, ref_grid, reward_table, u_prev, diverged, leader,
              leader_ok, use_ok, sensor, has_sensor, offsets, obs_dim, assemble, out):  # fmt: skip
    """One step's tail for ``E`` envs whose states ``x`` ``(E, N, m)`` have just moved.

    ``live`` the envs that moved, ``advance`` the envs whose command counts (``u_prev``),
    ``steps`` (in place) the control steps taken, ``diverged`` (in place) the divergence flags,
    ``leader`` (in place, ``global`` mode) the received leader signal, where ``leader_ok``
    ``(E, N)`` says which leader links delivered when ``use_ok`` (a DoS attack; every link
    otherwise). With ``assemble`` (``global`` mode) also the sensor deception and the
    observation; without, ``obs``, ``gamma`` and ``inj`` stay empty. ``reward_table`` is the
    :class:`~mas_envs.core.reward.RewardParams` as a plain tuple (:func:`mas_envs.core.jit.plain`).

    Fills ``out`` = :func:`tail_buffers` ``(obs, e_true, reward, t, truncated, active,
    u_prev_new, ref, gamma, inj)`` and returns True; False (a step past the end of the
    reference grid) means nothing was changed and the caller extends the grid.
    """
    rp = RewardParams(*reward_table)
    n_env, n_agents, m = x.shape
    obs, e_out, r_out, t, truncated, active, u_new, ref, gamma, inj = out
    new_div = np.empty(n_env, np.bool_)
    for e in range(n_env):
        if steps[e] + live[e] >= ref_grid.shape[0]:
            return False
    y_r = np.empty(n_env)
    for e in range(n_env):
        steps[e] += live[e]
        t[e] = steps[e] * rp.dt
        for k in range(m + 1):
            ref[e, k] = ref_grid[steps[e], k]
        y_r[e] = ref[e, 0]
    reward_kernel(x, y_r, u, u_prev, live, steps, rp, e_out, r_out, new_div)
    for e in range(n_env):
        diverged[e] |= new_div[e]
        active[e] = not diverged[e]
        truncated[e] = steps[e] >= rp.max_steps and not diverged[e]
        for i in range(n_agents):
            u_new[e, i] = u[e, i] / rp.u_max if advance[e] else u_prev[e, i]
    if assemble:
        for e in range(n_env):
            for i in range(n_agents):
                if use_ok and not leader_ok[e, i]:
                    continue
                for k in range(m + 1):
                    leader[e, i, k] = ref[e, k]
        if has_sensor:
            sensor_kernel(sensor, t, m, gamma, inj)
        assemble_global(x, t, leader, u_new, gamma, inj, has_sensor, offsets, obs)
    return True


#: envs per run of :func:`step_tail_parallel` (one thread takes a run at a time)
TAIL_RUN = 256


@nb.njit(parallel=True, **JIT)
def step_tail_parallel(x, u, live, advance, steps, ref_grid, reward_table, u_prev, diverged,
                       leader, leader_ok, use_ok, sensor, has_sensor, offsets, obs_dim, assemble,
                       out):  # fmt: skip
    """:func:`step_tail` with the envs spread over threads in runs of :data:`TAIL_RUN` (every
    env's tail is its own, so the bits are the same); for batches of at least
    :data:`~mas_envs.core.jit.PARALLEL_MIN_ENVS` envs. The reference grid is checked for
    every env first, so that a False return (the caller extends the grid) changes nothing."""
    n_env = x.shape[0]
    for e in range(n_env):
        if steps[e] + live[e] >= ref_grid.shape[0]:
            return False
    obs, e_out, r_out, t, truncated, active, u_new, ref, gamma, inj = out
    parts = (n_env + TAIL_RUN - 1) // TAIL_RUN
    for c in nb.prange(parts):
        a, b = c * TAIL_RUN, min((c + 1) * TAIL_RUN, n_env)
        ka, kb = (a, b) if assemble else (0, 0)  # obs, gamma, inj are empty without assemble
        ok_run = leader_ok[a:b] if use_ok else leader_ok[0:1]
        run_out = (obs[ka:kb], e_out[a:b], r_out[a:b], t[a:b], truncated[a:b], active[a:b],
                   u_new[a:b], ref[a:b], gamma[ka:kb], inj[ka:kb])  # fmt: skip
        step_tail(x[a:b], u[a:b], live[a:b], advance[a:b], steps[a:b], ref_grid, reward_table,
                  u_prev[a:b], diverged[a:b], leader[a:b], ok_run, use_ok, sensor[a:b],
                  has_sensor, offsets, obs_dim, assemble, run_out)  # fmt: skip
    return True
