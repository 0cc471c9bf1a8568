"""What one batched step returns (:class:`StepResult`), the names of its signal columns, and
a decision held for k control steps: its steps combined into one result (:func:`hold`), or
all k in one compiled pass (:func:`step_held_compiled`, where :func:`holds_in_one_pass`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mas_envs.core import jit
from mas_envs.core.held import held_buffers, held_steps
from mas_envs.core.tableau import method_code
from mas_envs.core.terms import SIG_D, SIG_OMEGA, SIG_RHO, SIG_U_APPLIED, SIG_ZETA

#: the columns of :attr:`StepResult.signals` (docs/model.md §3–4), each over the step, at its
#: start: ρ_i the gain fault, ζ_i the bias fault, d_i the channel gain, Ω_i the channel
#: injection, and the input the actuator applied
SIGNALS = {"gain_fault": SIG_RHO, "bias_fault": SIG_ZETA, "channel_gain": SIG_D,
           "channel_injection": SIG_OMEGA, "u_applied": SIG_U_APPLIED}  # fmt: skip
#: the fault and attack signals among :data:`SIGNALS` (what a rollout records as ``signals``)
FAULT_SIGNALS = ("gain_fault", "bias_fault", "channel_gain", "channel_injection")
#: their columns, in that order (consecutive in the kernel's layout: a slice is a view)
FAULT_SIGNAL_COLUMNS = slice(SIG_RHO, SIG_OMEGA + 1)


@dataclass
class StepResult:
    """Arrays of one batched step (fresh arrays every step).

    ``obs`` ``(E, N, D)`` float32, ``reward`` ``(E, N)``, ``terminated`` / ``truncated`` /
    ``diverged`` ``(E,)``, ``time`` ``(E,)`` after the step, true ``state`` ``(E, N, m)`` and
    ``tracking_error`` ``(E, N)`` after the step, ``u_commanded`` / ``u_applied`` ``(E, N)``
    and ``signals`` ``(E, N, 5)``, columns named by :data:`SIGNALS` (ρ, ζ, d, Ω, u_applied),
    ``gamma`` / ``injection`` ``(E, N, m)`` the sensor deception at the new time.
    """

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    diverged: np.ndarray
    time: np.ndarray
    state: np.ndarray
    tracking_error: np.ndarray
    u_commanded: np.ndarray
    u_applied: np.ndarray
    signals: np.ndarray
    gamma: np.ndarray
    injection: np.ndarray
    #: control steps each env advanced in this call (1, or up to k for :meth:`step_held`)
    steps_taken: np.ndarray | None = None


#: StepResult fields that a held step takes from each env's last step
_HELD_FIELDS = ("obs", "terminated", "truncated", "diverged", "time", "state", "tracking_error",
                "u_commanded", "u_applied", "signals", "gamma", "injection")  # fmt: skip


def hold(
    step: Callable[..., StepResult], u: np.ndarray, k: int, advance: np.ndarray | None
) -> StepResult:
    """``u`` held for ``k`` calls of ``step(u, advance=...)``, the envs' rewards summed over
    the steps each took; an env that terminates or truncates stops there (its rows are those
    of its last step, ``steps_taken`` counts them), the others finish their hold."""
    res = step(u, advance)
    if k == 1:
        return res
    reward = res.reward.copy()
    running = ~(res.terminated | res.truncated)
    if advance is not None:
        running &= advance
    taken = res.steps_taken
    for _ in range(k - 1):
        if not running.any():
            break
        nxt = step(u, advance=running)
        if running.all():  # every env took this step: its rows are all the newest
            res = nxt
            reward += nxt.reward
            taken += 1
        else:
            for name in _HELD_FIELDS:
                getattr(res, name)[running] = getattr(nxt, name)[running]
            reward[running] += nxt.reward[running]
            taken[running] += 1
        running &= ~(nxt.terminated | nxt.truncated)
    res.reward, res.steps_taken = reward, taken
    return res


def holds_in_one_pass(self, k: int, base: type) -> bool:
    """Whether the core ``self`` (of class ``base``, :class:`~mas_envs.batched.BatchedCore`,
    or a subclass) can run ``step_held``'s ``k`` steps as one compiled pass
    (:mod:`mas_envs.core.held`): ``global`` mode with no link attacked (no DoS, no jam), a
    batch below the threaded kernel's size, the reference grid long enough, and this class's own step and
    integration (a subclass that overrides them, e.g. a reference integrator, keeps them)."""
    return (
        self.scenario.graph.mode == "global"
        and not self.network.attacked_at_all
        and self.n_envs < jit.PARALLEL_MIN_ENVS
        and int(self.steps.max(initial=0)) + k < len(self._ref_grid)
        and type(self).step is base.step
        and type(self)._integrate is base._integrate
        and not self._needs_reset
    )


def step_held_compiled(self, u: np.ndarray, k: int, advance: np.ndarray | None) -> StepResult:
    """``core.step_held`` in one compiled pass (the same bits, ``tests/test_held.py``)."""
    sc = self.scenario
    u = np.asarray(u, dtype=float).reshape(self.n_envs, self.n_agents).clip(-sc.u_max, sc.u_max)
    u = np.ascontiguousarray(u)
    p = self._params()
    out = held_buffers(self.n_envs, self.n_agents, self.m, self.obs_dim)
    held_steps(
        self.x, u, k, self._all_envs if advance is None else np.asarray(advance, bool),
        self.steps, self._ref_grid, self._reward_t, self.u_prev, self.diverged, self._active,
        self.network.leader, self._all_links, self.sensor, self._has_sensor, self._offsets,
        self.obs_dim, sc.sim_dt, sc.substeps, method_code(sc.integrator), jit.plain(p.slots),
        p.time_exact, out,
    )  # fmt: skip
    x, obs, e_true, r, t, truncated, active, u_prev, sig, gamma, inj, taken = out
    self.x, self._active, self.u_prev = x, active, u_prev
    return StepResult(
        obs=obs, reward=r, terminated=self.diverged.copy(), truncated=truncated,
        diverged=self.diverged.copy(), time=t, state=x, tracking_error=e_true, u_commanded=u,
        u_applied=sig[..., SIG_U_APPLIED].copy(), signals=sig, gamma=gamma, injection=inj,
        steps_taken=taken,
    )  # fmt: skip
