"""Policies as plain callables, for tests/test_callable.py (``--policy module:function``)."""

from __future__ import annotations

import numpy as np


def zero(obs):
    return np.zeros(obs.shape[:2])


def wrong_shape(obs):
    return np.zeros(obs.shape[0])


def nan_at_step_3(obs, _calls=[0]):  # noqa: B006 - a call counter
    _calls[0] += 1
    a = np.zeros(obs.shape[:2])
    if _calls[0] > 3:
        a[1, 2] = np.nan
    return a


def too_big(obs):
    a = np.zeros(obs.shape[:2])
    a[0, 0] = 1.5
    return a


class PerAgentPD:
    """u_i = -u_max·(0.5·e_i + 0.2·ė_i) on the measured error (per-agent form: one follower's
    observations at a time), held for 5 steps."""

    per_agent = True
    decision_interval = 5

    def __call__(self, obs_i):
        e, e_dot = obs_i[:, 6], obs_i[:, 2] - obs_i[:, 4]  # error_measured; x̄_2 - ẏ_r (m = 2)
        return np.clip(-(0.5 * e + 0.2 * e_dot), -1, 1)


proportional = PerAgentPD()
