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
    info["links_blocked"] = (net.exists[None] & ~net.fresh).sum(axis=2)
    return info


def step_info(core: BatchedCore, res: StepResult, e: int = 0) -> dict[str, Any]:
    """The info of env ``e`` after ``res`` (fresh arrays: never the simulator's own)."""
    info: dict[str, Any] = {k: v[e] for k, v in batch_info(core, res).items()}
    info["time"] = float(info["time"])
    info["diverged"] = bool(info["diverged"])
    return info


def agent_infos(info: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Every follower's part of :func:`step_info` (whose arrays are fresh), follower ``i`` at
    index ``i``: its row of every per-follower entry (a row of the fresh array for a vector
    per follower, a Python number for a scalar per follower), the env-wide entries as they
    are. One pass per key, not per (key, follower): the ParallelEnv builds these every step."""
    columns = []
    for key, value in info.items():
        if isinstance(value, np.ndarray):
            rows = list(value) if value.ndim > 1 else value.tolist()
        else:
            rows = [value] * n
        columns.append((key, rows))
    return [{key: rows[i] for key, rows in columns} for i in range(n)]
