"""What one batched step returns (:class:`StepResult`), the names of its signal columns, and
how the steps of a held decision combine into one result (:func:`hold`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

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
