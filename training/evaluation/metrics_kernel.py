"""The §7 metrics of docs/model.md in one compiled pass per follower series (numba).

:func:`training.evaluation.metrics.compute_all` reads every series once here instead of a dozen numpy
passes over ``(batch, N, T)`` arrays (and the copies that make them time-last): a sweep chunk
of 1024 episodes spent 1.1 s of its 4.0 s in those passes. The results are numpy's to the bit:
the elementwise expressions are the numpy functions' own (:mod:`training.evaluation.metrics`), maxima
and minima are exact, and every sum runs in the order numpy's runs: pairwise
(:func:`controllers._basis_kernel.dot`, the order ``np.sum`` uses along a contiguous axis,
applied to a contiguous scratch copy of the terms) or, for the RMSE's masked window of a
batch, sample by sample (:func:`series_metrics`). ``tests/test_metrics.py`` compares the two
bit for bit, NaN and inf included.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from controllers._basis_kernel import dot
from mas_envs.core.jit import JIT

#: per-follower columns of :func:`series_metrics`' output, in this order
PER_FOLLOWER = ("settling_time", "steady_state_error", "control_effort",
                "control_effort_applied", "iae", "itae", "rmse", "max_u")  # fmt: skip


@nb.njit(inline="always", **JIT)
def _abs_or_inf(v):
    return abs(v) if math.isfinite(v) else np.inf


@nb.njit(inline="always", **JIT)
def _psum(buf, ones, n):
    """``np.sum(buf[:n])`` in numpy's pairwise order (``x·1.0 == x`` exactly)."""
    return dot(buf, ones, np.int64(0), np.int64(n))


@nb.njit(**JIT)
def _effort(u, tu, dt, buf, ones):
    """``sqrt(sum(where(finite(u), u², inf) · widths))``, widths ``diff(tu)`` then ``dt``."""
    n = u.shape[0]
    for k in range(n):
        v = u[k]
        sq = v * v if math.isfinite(v) else np.inf
        w = (tu[k + 1] - tu[k]) if k < n - 1 else dt
        buf[k] = sq * w
    return math.sqrt(_psum(buf, ones, n))


@nb.njit(**JIT)
def series_metrics(t, e, y, u_c, u_a, tu, dt, delta, k_ss, seq_window, per, dis, nonfinite):
    """Every (episode b, follower i) series of ``e``, ``y`` ``(B, N, T)`` on ``t`` and
    ``u_c``, ``u_a`` ``(B, N, Tu)`` on ``tu`` (the last hold ``dt``); the steady-state window
    is ``t[k_ss:]``. ``seq_window``: the RMSE's sum over the window runs sample by sample, as
    numpy's does for more than one series (its boolean-masked window is then not contiguous
    along time, so ``np.mean`` adds the samples in order; for a single series it is, and the
    sum is pairwise). Fills ``per`` ``(B, N, 8)`` (:data:`PER_FOLLOWER`), ``dis`` ``(B,)`` the
    disagreement and ``nonfinite`` ``(B,)`` whether any sample of ``e`` is not finite."""
    n_b, n_f, n_t = e.shape
    n_win = n_t - k_ss
    size = max(n_t, u_c.shape[2]) + 1
    buf = np.empty(size)
    ones = np.ones(size)
    for b in range(n_b):
        nonfinite[b] = False
        for i in range(n_f):
            # settling time: the sample after the last one outside the band (NaN is outside)
            last_out = -1
            for k in range(n_t - 1, -1, -1):
                if not (abs(e[b, i, k]) <= delta):
                    last_out = k
                    break
            if last_out < 0:
                st = t[0]
            elif last_out == n_t - 1:
                st = np.inf
            else:
                st = t[last_out + 1]
            sse = -np.inf
            for k in range(k_ss, n_t):
                sse = max(sse, _abs_or_inf(e[b, i, k]))
            # IAE and ITAE: trapezoids 0.5·(f[k+1] + f[k])·(t[k+1] - t[k]), f = |e| and t·|e|
            f0 = _abs_or_inf(e[b, i, 0])
            for k in range(n_t - 1):
                f1 = _abs_or_inf(e[b, i, k + 1])
                buf[k] = 0.5 * (f1 + f0) * (t[k + 1] - t[k])
                f0 = f1
            iae = _psum(buf, ones, n_t - 1)
            g0 = t[0] * abs(e[b, i, 0]) if math.isfinite(e[b, i, 0]) else np.inf
            for k in range(n_t - 1):
                v = e[b, i, k + 1]
                g1 = t[k + 1] * abs(v) if math.isfinite(v) else np.inf
                buf[k] = 0.5 * (g1 + g0) * (t[k + 1] - t[k])
                g0 = g1
            itae = _psum(buf, ones, n_t - 1)
            if seq_window:
                acc = 0.0
                for k in range(n_win):
                    w = _abs_or_inf(e[b, i, k_ss + k])
                    acc += w * w
            else:
                for k in range(n_win):
                    w = _abs_or_inf(e[b, i, k_ss + k])
                    buf[k] = w * w
                acc = _psum(buf, ones, n_win)
            rmse = math.sqrt(acc / n_win)
            max_u = -np.inf
            for k in range(u_c.shape[2]):
                max_u = max(max_u, _abs_or_inf(u_c[b, i, k]))
            for k in range(n_t):
                if not math.isfinite(e[b, i, k]):
                    nonfinite[b] = True
                    break
            per[b, i, 0] = st
            per[b, i, 1] = sse
            per[b, i, 2] = _effort(u_c[b, i], tu, dt, buf, ones)
            per[b, i, 3] = _effort(u_a[b, i], tu, dt, buf, ones)
            per[b, i, 4] = iae
            per[b, i, 5] = itae
            per[b, i, 6] = rmse
            per[b, i, 7] = max_u
        # disagreement: max over the window of (max_i y - min_i y), a non-finite spread -> inf
        worst = -np.inf
        for k in range(k_ss, n_t):
            hi, lo, nan = -np.inf, np.inf, False
            for i in range(n_f):
                v = y[b, i, k]
                if v != v:
                    nan = True
                hi = max(hi, v)
                lo = min(lo, v)
            spread = hi - lo
            if nan or not math.isfinite(spread):
                spread = np.inf
            worst = max(worst, spread)
        dis[b] = worst
