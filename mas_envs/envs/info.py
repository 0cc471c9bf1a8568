"""The ``info`` of a step, one rule for every view: the keys, in this order, and their values
for one env of the core (arrays over followers; the ParallelEnv hands each agent its row).

``time``, ``state`` (true x_i, per state), ``tracking_error`` (true y_i - y_r),
``u_commanded``, ``u_applied`` (at the step start), ``diverged``, the fault and attack
signals of :data:`mas_envs.batched.FAULT_SIGNALS` (``gain_fault`` ρ_i, ``bias_fault`` ζ_i,
``channel_gain`` d_i, ``channel_injection`` Ω_i), ``sensor_gain`` Γ_i and
``sensor_injection`` a_i (per state), ``links_blocked`` (links the DoS attack holds stale).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mas_envs.batched import FAULT_SIGNALS, SIGNALS, BatchedCore, StepResult

#: the info keys, in order
INFO_KEYS = ("time", "state", "tracking_error", "u_commanded", "u_applied", "diverged",
             *FAULT_SIGNALS, "sensor_gain", "sensor_injection", "links_blocked")  # fmt: skip

#: the columns of ``StepResult.signals`` that :func:`agent_infos` reads, looked up once
_RHO, _ZETA, _D, _OMEGA, _U_APPLIED = (SIGNALS[k] for k in (*FAULT_SIGNALS, "u_applied"))


def batch_info(core: BatchedCore, res: StepResult) -> dict[str, np.ndarray]:
    """Every info key as a fresh array over the core's envs (leading axis ``E``): the
    Gymnasium vector env hands these out, :func:`step_info` one env's row of them."""
    sig = res.signals
    net = core.network
    info: dict[str, np.ndarray] = {
        "time": np.asarray(res.time, float).copy(),
        "state": res.state.copy(),
        "tracking_error": res.tracking_error.copy(),
        "u_commanded": res.u_commanded.copy(),
        "u_applied": sig[..., SIGNALS["u_applied"]].copy(),
        "diverged": np.asarray(res.diverged, bool).copy(),
    }
    for name in FAULT_SIGNALS:
        info[name] = sig[..., SIGNALS[name]].copy()
    info["sensor_gain"] = res.gamma.copy()
    info["sensor_injection"] = res.injection.copy()
    info["links_blocked"] = net.stale_links()
    return info


def step_info(core: BatchedCore, res: StepResult, e: int = 0) -> dict[str, Any]:
    """The info of env ``e`` after ``res`` (fresh arrays: never the simulator's own)."""
    info: dict[str, Any] = {k: v[e] for k, v in batch_info(core, res).items()}
    info["time"] = float(info["time"])
    info["diverged"] = bool(info["diverged"])
    return info


def agent_infos(core: BatchedCore, res: StepResult, e: int = 0) -> list[dict[str, Any]]:
    """:func:`step_info` of env ``e`` split per follower, follower ``i`` at index ``i``: its row
    of every per-follower entry (a row of a fresh array for a vector per follower, a Python
    number for a scalar per follower), the env-wide entries as they are. The ParallelEnv builds
    these every step, so each array is split with one call (the same values as splitting
    :func:`step_info`: tests/test_info.py)."""
    rho, zeta, d, om, u_a = _RHO, _ZETA, _D, _OMEGA, _U_APPLIED
    sig = res.signals[e].tolist()  # one row of Python floats per follower
    err, u_c = res.tracking_error[e].tolist(), res.u_commanded[e].tolist()
    state, gamma, inj = res.state[e].copy(), res.gamma[e].copy(), res.injection[e].copy()
    blocked = core.network.stale_links_of(e)
    t, div = float(res.time[e]), bool(res.diverged[e])
    return [
        {"time": t, "state": state[i], "tracking_error": err[i], "u_commanded": u_c[i],
         "u_applied": s[u_a], "diverged": div, "gain_fault": s[rho], "bias_fault": s[zeta],
         "channel_gain": s[d], "channel_injection": s[om], "sensor_gain": gamma[i],
         "sensor_injection": inj[i], "links_blocked": blocked[i]}
        for i, s in enumerate(sig)
    ]  # fmt: skip
