"""What the two integration kernels share: their parameters (:class:`KernelParams`, built
by :func:`make_params` from the core's arrays) and the RK4 tableau.

The block kernel (:mod:`mas_envs.core.kernel`, envs innermost, vectorised) and the small-batch
kernel (:mod:`mas_envs.core.kernel_small`, one env at a time) read the same parameters and
give the same bits (``tests/test_kernel.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mas_envs.core.attacks import CHANNEL_GAIN_NEUTRAL, INJECTION_NEUTRAL
from mas_envs.core.fastmath import FAST_RANGE
from mas_envs.core.faults import BIAS_NEUTRAL, GAIN_NEUTRAL
from mas_envs.core.plant import (
    TRIG_CODES,
)
from mas_envs.core.terms import (
    B_FREQ,
    B_PHASE,
    D_FREQ,
    D_PHASE,
    G_FREQ,
    G_PHASE,
    G_STATE_COEF,
    J_FREQ,
    J_PHASE,
    J_STATE_COEF,
    P_FREQ,
)  # fmt: skip

#: the classical RK4 tableau, shared by both kernels
RK4_C = (0.0, 0.5, 0.5, 1.0)  # stage times (fraction of h)
RK4_A = (0.5, 0.5, 1.0)  # next stage's offset along the current slope (fraction of h)
RK4_W = (1.0, 2.0, 2.0, 1.0)  # weights (/6)


class KernelParams(NamedTuple):
    """Everything the kernel reads besides the state and the inputs, built once per core and
    rebuilt (``BatchedCore._integrate``, on the next step) after a reset redraws per-env rows.

    ``codes`` ``(N, m, Q)`` int term kinds and ``terms`` ``(N, m, Q, 3)`` = (coef, freq, input)
    (per follower, shared by the envs: :mod:`mas_envs.core.plant`); ``dist`` ``(N, m, Qd, 3)``
    disturbances (amplitude, freq, phase); per-env rows, env last: ``gain`` ``(N, Kg, 9, E)``,
    ``bias`` ``(N, Kb, 6, E)``, ``chgain`` ``(N, Kc, 4, E)``, ``inj`` ``(N, Ki, 6, E)``
    (:mod:`mas_envs.core.faults`, :mod:`mas_envs.core.attacks`); ``x_scale`` the largest
    coefficient multiplying a state inside a sin/cos (for the fast-range test);
    ``time_exact`` True when a time argument (``freq·t + phase`` up to the episode's end) can
    leave the fast sin/cos range, which forces libm everywhere; ``gain_on`` … ``inj_on``
    ``(N, K)`` False where a slot holds the neutral row in every env (ρ·1, ζ + 0, d·1, Ω + 0:
    skipping it changes no bit, and saves its sin/cos).
    """

    codes: np.ndarray
    terms: np.ndarray
    dist: np.ndarray
    gain: np.ndarray
    bias: np.ndarray
    chgain: np.ndarray
    inj: np.ndarray
    x_scale: float
    time_exact: bool
    gain_on: np.ndarray
    bias_on: np.ndarray
    chgain_on: np.ndarray
    inj_on: np.ndarray


def _slots_on(rows: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """``(N, K)`` True where any env's row ``(E, N, K, W)`` differs from ``neutral``."""
    return np.ascontiguousarray(np.any(rows != neutral, axis=(0, 3)))


def env_last(rows: np.ndarray) -> np.ndarray:
    """``(E, N, K, W)`` per-env rows as the kernel's ``(N, K, W, E)`` (C-contiguous)."""
    return np.ascontiguousarray(np.moveaxis(rows, 0, -1))


def make_params(codes, terms, dist, gain, bias, chgain, inj, t_max=0.0) -> KernelParams:
    """:class:`KernelParams` from the core's arrays (per-env rows given env first); ``t_max``
    the latest time the kernel will see (the episode's end)."""
    t_args = [(dist[..., D_FREQ], dist[..., D_PHASE]), (gain[..., G_FREQ], gain[..., G_PHASE]),
              (bias[..., B_FREQ], bias[..., B_PHASE]), (inj[..., J_FREQ], inj[..., J_PHASE])]  # fmt: skip
    reach = max((float(np.max(np.abs(f) * t_max + np.abs(ph), initial=0.0)) for f, ph in t_args))
    trig = np.isin(codes, TRIG_CODES)
    x_scale = float(np.max(np.abs(terms[..., P_FREQ]) * trig, initial=1.0))
    x_scale = max(x_scale, float(np.max(np.abs(gain[..., G_STATE_COEF]), initial=0.0)))
    x_scale = max(x_scale, float(np.max(np.abs(inj[..., J_STATE_COEF]), initial=0.0)), 1.0)
    return KernelParams(
        np.ascontiguousarray(codes, np.int64), np.ascontiguousarray(terms, np.float64),
        np.ascontiguousarray(dist, np.float64), env_last(gain), env_last(bias),
        env_last(chgain), env_last(inj), x_scale, not reach <= FAST_RANGE,
        _slots_on(gain, GAIN_NEUTRAL), _slots_on(bias, BIAS_NEUTRAL),
        _slots_on(chgain, CHANNEL_GAIN_NEUTRAL), _slots_on(inj, INJECTION_NEUTRAL),
    )  # fmt: skip
