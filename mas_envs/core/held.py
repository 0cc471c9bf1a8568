"""A decision held for ``k`` control steps, in one compiled pass (docs/model.md §11).

A learned policy decides every ``k`` control steps and holds its command in between
(:meth:`mas_envs.BatchedCore.step_held`). Step by step, each of those ``k`` steps is the
integration kernel, the compiled tail (:func:`mas_envs.core.step_tail.step_tail`) and the
Python around them; at the batch sizes training uses (8–32 envs) the Python and the
observation of the intermediate steps, which nobody reads, cost about as much as the
integration itself. :func:`held_steps` runs the ``k`` steps' kernel and scoring in one call
and assembles the observation once, after the last step.

It calls the same compiled functions, in the same order and on the same values, as ``k`` calls
of :meth:`~mas_envs.BatchedCore.step` with ``step_held``'s bookkeeping (an env that terminates
or truncates inside the hold stops there; the reward is summed over the steps each env took;
the fault and attack signals are those of each env's last step), so both give the same bits
(``tests/test_held.py``). It covers the common case, ``global`` mode without a DoS attack and
a batch below the threaded kernel's size; the core takes the step-by-step path otherwise.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from mas_envs.core import kernel
from mas_envs.core.jit import JIT
from mas_envs.core.kernel_params import SlotParams
from mas_envs.core.observation import assemble_global
from mas_envs.core.reward import RewardParams
from mas_envs.core.sensor_signals import sensor_kernel
from mas_envs.core.step_tail import step_tail, tail_buffers


def held_buffers(n_env: int, n_agents: int, m: int, obs_dim: int) -> tuple[np.ndarray, ...]:
    """The arrays :func:`held_steps` fills, fresh: ``(x, obs, e_true, reward, t, truncated,
    active, u_prev, signals, gamma, inj, taken)``. The caller allocates them: an array a
    compiled function returns costs about 1 µs to hand back to Python (12 per hold)."""
    return (
        np.empty((n_env, n_agents, m)), np.empty((n_env, n_agents, obs_dim), np.float32),
        np.empty((n_env, n_agents)), np.zeros((n_env, n_agents)), np.empty(n_env),
        np.empty(n_env, np.bool_), np.empty(n_env, np.bool_), np.empty((n_env, n_agents)),
        np.empty((n_env, n_agents, 5)), np.zeros((n_env, n_agents, m)),
        np.zeros((n_env, n_agents, m)), np.zeros(n_env, np.int64),
    )  # fmt: skip


@nb.njit(**JIT)
def held_steps(x, u, k, advance, steps, ref_grid, reward_table, u_prev, diverged, active, leader,
               all_links, sensor, has_sensor, offsets, obs_dim, h, n_sub, method, slots, time_exact,
               out):  # fmt: skip
    """Hold the clipped command ``u`` ``(E, N)`` for up to ``k`` control steps from state ``x``.

    ``advance`` ``(E,)`` the envs that take the first step (all, for a plain hold), ``active``
    the envs not frozen by a divergence; ``steps``, ``diverged`` and ``leader`` are updated in
    place as by ``k`` steps (``all_links`` the core's every-link-delivers placeholder); ``h``,
    ``n_sub``, ``method`` the integration; ``slots``, ``time_exact`` the block kernel's
    parameters (:class:`~mas_envs.core.kernel_params.KernelParams`' fields, the slot table and
    ``reward_table`` as plain tuples: :func:`mas_envs.core.jit.plain`). The caller guarantees
    that the reference grid ``ref_grid`` covers ``steps + k``.

    Fills ``out`` = :func:`held_buffers` ``(x, obs, e_true, reward, t, truncated, active,
    u_prev, signals, gamma, inj, taken)``: the last step's results, with ``reward`` summed and
    ``signals`` taken from each env's last step, ``taken`` the control steps each env took.
    """
    n_env, n_agents, m = x.shape
    x_out, obs, e_out, reward, t_out, trunc_out, active_out, u_out, sig, gamma, injection, taken = (
        out
    )
    dt = RewardParams(*reward_table).dt
    running = advance.copy()
    sig_j = np.empty((n_env, n_agents, 5))
    x_cur = x
    n_blocks = SlotParams(*slots).blocks.shape[0]
    first = True
    e_true = np.empty((n_env, n_agents))
    t = np.empty(n_env)
    truncated = np.zeros(n_env, np.bool_)
    for _ in range(k):
        if not first:
            any_running = False
            for e in range(n_env):
                any_running |= running[e]
            if not any_running:
                break
        live = active & running
        t0 = np.empty(n_env)
        for e in range(n_env):
            t0[e] = steps[e] * dt
        x_new = np.empty_like(x)
        kernel._blocks(x_cur, u, t0, h, n_sub, method, slots, live, x_new, sig_j, 0, n_blocks,
                       time_exact)  # fmt: skip
        x_cur = x_new
        tail = tail_buffers(n_env, n_agents, m, obs_dim, False)
        step_tail(x_new, u, live, running, steps, ref_grid, reward_table, u_prev, diverged,
                  leader, all_links, False, sensor, False, offsets, obs_dim, False, tail)  # fmt: skip
        _, e_true, r, t, truncated, active, u_prev, _, _, _ = tail
        for e in range(n_env):
            if first or running[e]:
                taken[e] += live[e]
                for i in range(n_agents):  # the first step's reward as it is (-0.0 kept)
                    reward[e, i] = r[e, i] if first else reward[e, i] + r[e, i]
                    for c in range(5):
                        sig[e, i, c] = sig_j[e, i, c]
            running[e] = running[e] and not (diverged[e] or truncated[e])
        first = False
    # the observation of the last step (global mode, every leader link delivers: §4)
    for e in range(n_env):
        for i in range(n_agents):
            for c in range(m + 1):
                leader[e, i, c] = ref_grid[steps[e], c]
    if has_sensor:
        sensor_kernel(sensor, t, m, gamma, injection)
    assemble_global(x_cur, t, leader, u_prev, gamma, injection, has_sensor, offsets, obs)
    x_out[...] = x_cur
    e_out[...] = e_true
    t_out[...] = t
    trunc_out[...] = truncated
    active_out[...] = active
    u_out[...] = u_prev
