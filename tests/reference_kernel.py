"""The previous integration kernel (scalar libm sin/cos, one (env, follower) at a time), kept
as an independent reference for the tests of :mod:`mas_envs.core.kernel`.

Implements the signal path of docs/model.md §2, steps 4-6, per follower i and substep:

    ũ_i     = d_i(t)·u_i + Ω_i(x_i, t)                   control-channel deception, eq. (2.3)
    u_i^app = ρ_i(x_i, t)·ũ_i + ζ_i(t)                  actuator fault, eq. (2.4)
    ẋ_ik    = x_i,k+1 + f_ik(x_i) + w_ik(t)  (k < m),   ẋ_im = f_im(x_i) + u_i^app + w_im(t)   eq. (2.1)

with the commanded ``u_i`` held over the control step (zero-order hold) and ρ, ζ, d, Ω, w
evaluated at every Runge-Kutta stage (or Euler substep; ``method`` 0 Euler, 1 RK4, 2
Butcher's sixth-order RK6). The term encodings are documented in
:mod:`mas_envs.core.plant`, :mod:`mas_envs.core.faults` and :mod:`mas_envs.core.attacks`.
Windows (fault / attack onset and end times) are tested at the midpoint of each substep, so
a step that ends exactly at an onset is integrated entirely with the pre-onset value (the
right-hand side jumps there; an onset inside a substep is resolved to the nearer side).
The followers are independent given ``u`` (the coupling is only through the controller), so the
loop runs in parallel over envs.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_C = np.array([0.0, 0.5, 0.5, 1.0])  # stage times (fraction of h)
_A = np.array([0.5, 0.5, 1.0])  # next stage's offset along the current slope
_W = np.array([1.0, 2.0, 2.0, 1.0])  # weights (/6)
# Butcher's 7-stage sixth-order method (Hairer, Nørsett & Wanner, Solving ODEs I, §II.5),
# written here in its textbook form x + h·Σ b_s·k_s (the kernels keep integer weights / 120)
_C6 = np.array([0.0, 1 / 3, 2 / 3, 1 / 3, 1 / 2, 1 / 2, 1.0])
_A6 = np.zeros((7, 7))
for _s, _row in enumerate([[], [1 / 3], [0, 2 / 3], [1 / 12, 1 / 3, -1 / 12],
                           [-1 / 16, 9 / 8, -3 / 16, -3 / 8], [0, 9 / 8, -3 / 8, -3 / 4, 1 / 2],
                           [9 / 44, -9 / 11, 63 / 44, 18 / 11, 0, -16 / 11]]):  # fmt: skip
    _A6[_s, : len(_row)] = _row
_B6 = np.array([11 / 120, 0.0, 27 / 40, 27 / 40, -4 / 15, -4 / 15, 11 / 120])


@nb.njit(inline="always", **_JIT)
def _f(codes, params, dist, i, k, x, t):
    """f_ik(x) + w_ik(t) for follower i, state k (0-based)."""
    s = 0.0
    for q in range(codes.shape[2]):
        c = codes[i, k, q]
        if c == 0:
            continue
        coef = params[i, k, q, 0]
        fr = params[i, k, q, 1]
        xj = x[int(params[i, k, q, 2])]
        if c == 1:
            s += coef * xj * math.sin(fr * xj)
        elif c == 2:
            s += coef * xj * math.cos(fr * xj)
        elif c == 3:
            s += coef * xj
        elif c == 4:
            s += coef * math.sin(fr * xj)
        elif c == 5:
            s += coef * xj * xj * xj
        elif c == 6:
            s += coef * math.tanh(fr * xj)
    for q in range(dist.shape[2]):
        a = dist[i, k, q, 0]
        if a != 0.0:
            s += a * math.sin(dist[i, k, q, 1] * t + dist[i, k, q, 2])
    return s


@nb.njit(inline="always", **_JIT)
def _rho(gain, e, i, x1, t, tw):
    """ρ_i(x, t): product of the windowed gain terms (eq. 2.4, docs/model.md §3)."""
    r = 1.0
    for q in range(gain.shape[2]):
        if gain[e, i, q, 7] <= tw < gain[e, i, q, 8]:
            v = gain[e, i, q, 0] + gain[e, i, q, 5] * (t - gain[e, i, q, 7])
            amp = gain[e, i, q, 1]
            if amp != 0.0:
                v += amp * math.sin(gain[e, i, q, 2] * x1 + gain[e, i, q, 3] * t + gain[e, i, q, 4])
            r *= max(gain[e, i, q, 6], v)
    return r


@nb.njit(inline="always", **_JIT)
def _zeta(bias, e, i, t, tw):
    """ζ_i(t): sum of the windowed bias terms."""
    z = 0.0
    for q in range(bias.shape[2]):
        if bias[e, i, q, 4] <= tw < bias[e, i, q, 5]:
            z += bias[e, i, q, 0]
            amp = bias[e, i, q, 1]
            if amp != 0.0:
                z += amp * math.cos(bias[e, i, q, 2] * t + bias[e, i, q, 3])
    return z


@nb.njit(inline="always", **_JIT)
def _channel(chgain, inj, e, i, x1, t, tw):
    """(d_i(t), Ω_i(x, t)) of the control-channel deception (eq. 2.3)."""
    d = 1.0
    for q in range(chgain.shape[2]):
        inside = chgain[e, i, q, 2] <= tw < chgain[e, i, q, 3]
        d *= chgain[e, i, q, 1] if inside else chgain[e, i, q, 0]
    om = 0.0
    for q in range(inj.shape[2]):
        amp = inj[e, i, q, 0]
        if inj[e, i, q, 4] <= tw < inj[e, i, q, 5] and amp != 0.0:
            om += amp * math.sin(inj[e, i, q, 1] * t + inj[e, i, q, 2] * x1 + inj[e, i, q, 3])
    return d, om


@nb.njit(inline="always", **_JIT)
def _deriv(x, out, u, t, tw, e, i, codes, params, dist, gain, bias, chgain, inj):
    m = x.shape[0]
    for k in range(m - 1):
        out[k] = x[k + 1] + _f(codes, params, dist, i, k, x, t)
    d, om = _channel(chgain, inj, e, i, x[0], t, tw)
    u_app = _rho(gain, e, i, x[0], t, tw) * (d * u + om) + _zeta(bias, e, i, t, tw)
    out[m - 1] = _f(codes, params, dist, i, m - 1, x, t) + u_app


@nb.njit(**_JIT)
def _env_step(e, x, u, t0, h, n_sub, method, codes, params, dist, gain, bias, chgain, inj, active,
              out_x, out_sig):  # fmt: skip
    """One control step of env ``e`` (all its followers); see :func:`control_step`."""
    n_agents, m = x.shape[1], x.shape[2]
    kk = np.empty(m)
    acc = np.empty(m)
    tmp = np.empty(m)
    xs = np.empty(m)
    for i in range(n_agents):
        for j in range(m):
            xs[j] = x[e, i, j]
        ui = u[e, i]
        t = t0[e]
        tw = t + 0.5 * h  # window tests at the first substep's midpoint (see _WINDOW note)
        d, om = _channel(chgain, inj, e, i, xs[0], t, tw)
        rho = _rho(gain, e, i, xs[0], t, tw)
        zeta = _zeta(bias, e, i, t, tw)
        out_sig[e, i, 0] = rho
        out_sig[e, i, 1] = zeta
        out_sig[e, i, 2] = d
        out_sig[e, i, 3] = om
        out_sig[e, i, 4] = rho * (d * ui + om) + zeta
        if active[e]:
            for s in range(n_sub):
                ts = t0[e] + s * h
                tw = ts + 0.5 * h
                if method == 2:
                    ks = np.empty((7, m))
                    for stage in range(7):
                        for j in range(m):
                            tmp[j] = xs[j]
                            for q in range(stage):
                                tmp[j] += h * _A6[stage, q] * ks[q, j]
                        _deriv(tmp, kk, ui, ts + h * _C6[stage], tw, e, i, codes, params, dist,
                               gain, bias, chgain, inj)  # fmt: skip
                        ks[stage] = kk
                    for j in range(m):
                        for q in range(7):
                            xs[j] += h * _B6[q] * ks[q, j]
                elif method == 1:
                    # classical RK4: stages at ts, ts + h/2, ts + h/2, ts + h
                    for j in range(m):
                        acc[j] = 0.0
                        tmp[j] = xs[j]
                    for stage in range(4):
                        tc = ts + h * _C[stage]
                        _deriv(
                            tmp, kk, ui, tc, tw, e, i, codes, params, dist, gain, bias, chgain, inj
                        )
                        for j in range(m):
                            acc[j] += _W[stage] * kk[j]
                            if stage < 3:
                                tmp[j] = xs[j] + h * _A[stage] * kk[j]
                    for j in range(m):
                        xs[j] += h / 6.0 * acc[j]
                else:
                    _deriv(xs, kk, ui, ts, tw, e, i, codes, params, dist, gain, bias, chgain, inj)
                    for j in range(m):
                        xs[j] += h * kk[j]
        for j in range(m):
            out_x[e, i, j] = xs[j]


@nb.njit(**_JIT)
def control_step_serial(
    x, u, t0, h, n_sub, method, codes, params, dist, gain, bias, chgain, inj, active, out_x, out_sig
):
    """Advance ``x`` ``(E, N, m)`` by ``n_sub`` substeps of length ``h`` under commanded ``u``
    ``(E, N)`` from times ``t0`` ``(E,)``; envs with ``active[e] == False`` are copied.

    ``out_sig`` ``(E, N, 5)`` receives (ρ, ζ, d, Ω, u_applied) at the start of the step.
    """
    for e in range(x.shape[0]):
        _env_step(e, x, u, t0, h, n_sub, method, codes, params, dist, gain, bias, chgain, inj, active,
                  out_x, out_sig)  # fmt: skip


@nb.njit(parallel=True, **_JIT)
def control_step_parallel(
    x, u, t0, h, n_sub, method, codes, params, dist, gain, bias, chgain, inj, active, out_x, out_sig
):
    """:func:`control_step_serial` with the envs spread over threads."""
    for e in nb.prange(x.shape[0]):
        _env_step(e, x, u, t0, h, n_sub, method, codes, params, dist, gain, bias, chgain, inj, active,
                  out_x, out_sig)  # fmt: skip


PARALLEL_MIN_ENVS = 16


def control_step(x, *args):
    """Dispatch to the serial or the parallel build by batch size."""
    fn = control_step_parallel if x.shape[0] >= PARALLEL_MIN_ENVS else control_step_serial
    fn(x, *args)


def warm_up() -> None:
    """Compile the kernel (cached on disk after the first run)."""
    e, n, m = 1, 1, 2
    z = np.zeros
    control_step(
        z((e, n, m)), z((e, n)), z(e), 0.001, 1, True,
        z((n, m, 1), np.int64), z((n, m, 1, 3)), z((n, m, 1, 3)),
        z((e, n, 1, 9)), z((e, n, 1, 6)), z((e, n, 1, 4)), z((e, n, 1, 6)),
        np.ones(e, bool), z((e, n, m)), z((e, n, 5)),
    )  # fmt: skip
