"""The integration kernel: one control step for every (env, follower), compiled with numba.

Implements the signal path of docs/model.md §2, steps 4-6, per follower i and substep:

    ũ_i     = d_i(t)·u_i + Ω_i(x_i, t)                   control-channel deception, eq. (2.3)
    u_i^app = ρ_i(x_i, t)·ũ_i + ζ_i(t)                  actuator fault, eq. (2.4)
    ẋ_ik    = x_i,k+1 + f_ik(x_i) + w_ik(t)  (k < m),   ẋ_im = f_im(x_i) + u_i^app + w_im(t)   eq. (2.1)

with the commanded ``u_i`` held over the control step (zero-order hold) and ρ, ζ, d, Ω, w
evaluated at every RK4 stage (or Euler substep). Windows (fault / attack onset and end) follow
the one rule, :func:`mas_envs.core.windowed.in_window`, tested at the midpoint of each substep.

Layout (structure of arrays, env axis last and innermost): states ``(N, m, E)``, per-env
parameter rows ``(N, K, width, E)``. Every loop over envs is branch-free — the term kind, the
number of terms and the stage are loop-invariant, window tests are selects and sin/cos are
:mod:`mas_envs.core.fastmath` — so LLVM vectorises it. Envs are processed in blocks of
``BLOCK`` (cache-sized), spread over threads for large batches. A substep whose state arguments
leave the fast sin/cos range (only a state that has already diverged by orders of magnitude)
falls back to libm for its block.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from mas_envs.core.fastmath import FAST_RANGE, cos_checked, fcos, fsin, sin_checked
from mas_envs.core.jit import JIT, dispatch
from mas_envs.core.plant import (
    CODE_CUBIC,
    CODE_LINEAR,
    CODE_SIN,
    CODE_TANH,
    CODE_X_COS,
    CODE_X_SIN,
    TRIG_CODES,
)
from mas_envs.core.windowed import in_window_jit as in_window

#: envs per block (scratch arrays of a block stay in L1/L2)
BLOCK = 256
_C = (0.0, 0.5, 0.5, 1.0)  # RK4 stage times (fraction of h)
_A = (0.5, 0.5, 1.0)  # next stage's offset along the current slope (fraction of h)
_W = (1.0, 2.0, 2.0, 1.0)  # RK4 weights (/6)


class KernelParams(NamedTuple):
    """Everything the kernel reads besides the state and the inputs, built once per core and
    refreshed (``BatchedCore._refresh_params``) after a reset redraws per-env rows.

    ``codes`` ``(N, m, Q)`` int term kinds and ``terms`` ``(N, m, Q, 3)`` = (coef, freq, input)
    (per follower, shared by the envs: :mod:`mas_envs.core.plant`); ``dist`` ``(N, m, Qd, 3)``
    disturbances (amplitude, freq, phase); per-env rows, env last: ``gain`` ``(N, Kg, 9, E)``,
    ``bias`` ``(N, Kb, 6, E)``, ``chgain`` ``(N, Kc, 4, E)``, ``inj`` ``(N, Ki, 6, E)``
    (:mod:`mas_envs.core.faults`, :mod:`mas_envs.core.attacks`); ``x_scale`` the largest
    coefficient multiplying a state inside a sin/cos (for the fast-range test);
    ``time_exact`` True when a time argument (``freq·t + phase`` up to the episode's end) can
    leave the fast sin/cos range, which forces libm everywhere.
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


def env_last(rows: np.ndarray) -> np.ndarray:
    """``(E, N, K, W)`` per-env rows as the kernel's ``(N, K, W, E)`` (C-contiguous)."""
    return np.ascontiguousarray(np.moveaxis(rows, 0, -1))


def make_params(codes, terms, dist, gain, bias, chgain, inj, t_max=0.0) -> KernelParams:
    """:class:`KernelParams` from the core's arrays (per-env rows given env first); ``t_max``
    the latest time the kernel will see (the episode's end)."""
    t_args = [(dist[..., 1], dist[..., 2]), (gain[..., 3], gain[..., 4]),
              (bias[..., 2], bias[..., 3]), (inj[..., 1], inj[..., 3])]  # fmt: skip
    reach = max((float(np.max(np.abs(f) * t_max + np.abs(ph), initial=0.0)) for f, ph in t_args))
    trig = np.isin(codes, TRIG_CODES)
    x_scale = float(np.max(np.abs(terms[..., 1]) * trig, initial=1.0))
    x_scale = max(x_scale, float(np.max(np.abs(gain[..., 2]), initial=0.0)))
    x_scale = max(x_scale, float(np.max(np.abs(inj[..., 2]), initial=0.0)), 1.0)
    return KernelParams(
        np.ascontiguousarray(codes, np.int64), np.ascontiguousarray(terms, np.float64),
        np.ascontiguousarray(dist, np.float64), env_last(gain), env_last(bias),
        env_last(chgain), env_last(inj), x_scale, not reach <= FAST_RANGE,
    )  # fmt: skip


# ------------------------------------------------------------------------------ right-hand side
def _make_deriv(sin, cos):
    """The right-hand side compiled with the given sin/cos: :func:`fsin` / :func:`fcos` (the
    vectorised fast path) or libm-checked (the fallback). Built twice so that neither has a
    branch on the choice inside its loops."""

    @nb.njit(inline="always", **JIT)
    def plant_terms(p, i, k, xs, tc, n, sc):
        """``sc[4, :n] += f_ik(x) + w_ik(t)`` for the block's envs (one pass per term)."""
        for q in range(p.codes.shape[2]):
            c = p.codes[i, k, q]
            if c == 0:
                continue
            coef = p.terms[i, k, q, 0]
            fr = p.terms[i, k, q, 1]
            j = int(p.terms[i, k, q, 2])
            if c == CODE_X_SIN:
                for e in range(n):
                    sc[4, e] += coef * xs[j, e] * sin(fr * xs[j, e])
            elif c == CODE_X_COS:
                for e in range(n):
                    sc[4, e] += coef * xs[j, e] * cos(fr * xs[j, e])
            elif c == CODE_LINEAR:
                for e in range(n):
                    sc[4, e] += coef * xs[j, e]
            elif c == CODE_SIN:
                for e in range(n):
                    sc[4, e] += coef * sin(fr * xs[j, e])
            elif c == CODE_CUBIC:
                for e in range(n):
                    sc[4, e] += coef * xs[j, e] * xs[j, e] * xs[j, e]
            elif c == CODE_TANH:
                for e in range(n):
                    sc[4, e] += coef * math.tanh(fr * xs[j, e])
        for q in range(p.dist.shape[2]):
            a = p.dist[i, k, q, 0]
            if a != 0.0:
                w, ph = p.dist[i, k, q, 1], p.dist[i, k, q, 2]
                for e in range(n):
                    sc[4, e] += a * sin(w * tc[e] + ph)

    @nb.njit(inline="always", **JIT)
    def actuator(p, i, xs, tc, tw, e0, n, sc):
        """ρ_i, ζ_i (eq. 2.4) and d_i, Ω_i (eq. 2.3) of the block's envs at stage time ``tc``
        (windows tested at ``tw``)."""
        for e in range(n):
            sc[0, e] = 1.0
            sc[1, e] = 0.0
            sc[2, e] = 1.0
            sc[3, e] = 0.0
        g, b, cg, ij = p.gain, p.bias, p.chgain, p.inj
        for q in range(g.shape[1]):
            for e in range(n):
                ee = e0 + e
                t = tc[e]
                v = g[i, q, 0, ee] + g[i, q, 5, ee] * (t - g[i, q, 7, ee])
                arg = g[i, q, 2, ee] * xs[0, e] + g[i, q, 3, ee] * t + g[i, q, 4, ee]
                v += g[i, q, 1, ee] * sin(arg)
                v = max(g[i, q, 6, ee], v)
                inside = in_window(g[i, q, 7, ee], g[i, q, 8, ee], tw[e])
                sc[0, e] *= v if inside else 1.0
        for q in range(b.shape[1]):
            for e in range(n):
                ee = e0 + e
                z = b[i, q, 1, ee] * cos(b[i, q, 2, ee] * tc[e] + b[i, q, 3, ee])
                inside = in_window(b[i, q, 4, ee], b[i, q, 5, ee], tw[e])
                sc[1, e] += b[i, q, 0, ee] if inside else 0.0
                sc[1, e] += z if inside else 0.0
        for q in range(cg.shape[1]):
            for e in range(n):
                ee = e0 + e
                inside = in_window(cg[i, q, 2, ee], cg[i, q, 3, ee], tw[e])
                sc[2, e] *= cg[i, q, 1, ee] if inside else cg[i, q, 0, ee]
        for q in range(ij.shape[1]):
            for e in range(n):
                ee = e0 + e
                arg = ij[i, q, 1, ee] * tc[e] + ij[i, q, 2, ee] * xs[0, e] + ij[i, q, 3, ee]
                w = ij[i, q, 0, ee] * sin(arg)
                inside = in_window(ij[i, q, 4, ee], ij[i, q, 5, ee], tw[e])
                sc[3, e] += w if inside else 0.0

    @nb.njit(inline="always", **JIT)
    def deriv(p, i, xs, tc, tw, e0, n, u, kk, sc):
        """``kk[k, :n]`` = ẋ_ik for the block (eq. 2.1 with the actuator path of eq.
        2.3-2.4); ``sc`` ``(5, n)`` scratch receives (ρ, ζ, d, Ω) and the plant terms."""
        m = xs.shape[0]
        for k in range(m):
            for e in range(n):
                sc[4, e] = 0.0
            plant_terms(p, i, k, xs, tc, n, sc)
            if k < m - 1:
                for e in range(n):
                    kk[k, e] = xs[k + 1, e] + sc[4, e]
            else:
                for e in range(n):
                    kk[k, e] = sc[4, e]
        actuator(p, i, xs, tc, tw, e0, n, sc)
        for e in range(n):
            kk[m - 1, e] += sc[0, e] * (sc[2, e] * u[e] + sc[3, e]) + sc[1, e]

    return deriv


_deriv_fast = _make_deriv(fsin, fcos)
_deriv_exact = _make_deriv(sin_checked, cos_checked)


# ------------------------------------------------------------------------------ one block
@nb.njit(**JIT)
def _block(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, e0, e1, time_exact):
    n_agents, m = x.shape[0], x.shape[1]
    n = e1 - e0
    xs = np.empty((m, n))
    tmp = np.empty((m, n))
    acc = np.empty((m, n))
    kk = np.empty((m, n))
    sc = np.empty((5, n))
    ub = np.empty(n)
    tc = np.empty(n)
    tw = np.empty(n)
    limit = FAST_RANGE / p.x_scale
    for i in range(n_agents):
        for k in range(m):
            for e in range(n):
                xs[k, e] = x[i, k, e0 + e]
        for e in range(n):
            ub[e] = u[i, e0 + e]
        for s in range(n_sub):
            for e in range(n):
                tw[e] = (t0[e0 + e] + s * h) + 0.5 * h
            big = 0.0
            for k in range(m):
                for e in range(n):
                    if active[e0 + e]:  # a frozen diverged env does not switch its block
                        big = max(big, abs(xs[k, e]))
            exact = time_exact or not (big <= limit)  # NaN: exact too
            if rk4:
                for k in range(m):
                    for e in range(n):
                        acc[k, e] = 0.0
                        tmp[k, e] = xs[k, e]
                for stage in range(4):
                    for e in range(n):
                        tc[e] = (t0[e0 + e] + s * h) + h * _C[stage]
                    if exact:
                        _deriv_exact(p, i, tmp, tc, tw, e0, n, ub, kk, sc)
                    else:
                        _deriv_fast(p, i, tmp, tc, tw, e0, n, ub, kk, sc)
                    if s == 0 and stage == 0:
                        _signals(out_sig, i, e0, n, sc, ub)
                    nxt = h * _A[stage] if stage < 3 else 0.0
                    w = _W[stage]
                    for k in range(m):
                        for e in range(n):
                            acc[k, e] += w * kk[k, e]
                            tmp[k, e] = xs[k, e] + nxt * kk[k, e]
                for k in range(m):
                    for e in range(n):
                        xs[k, e] += h / 6.0 * acc[k, e]
            else:
                for e in range(n):
                    tc[e] = t0[e0 + e] + s * h
                if exact:
                    _deriv_exact(p, i, xs, tc, tw, e0, n, ub, kk, sc)
                else:
                    _deriv_fast(p, i, xs, tc, tw, e0, n, ub, kk, sc)
                if s == 0:
                    _signals(out_sig, i, e0, n, sc, ub)
                for k in range(m):
                    for e in range(n):
                        xs[k, e] += h * kk[k, e]
        for k in range(m):
            for e in range(n):
                ee = e0 + e
                out_x[i, k, ee] = xs[k, e] if active[ee] else x[i, k, ee]


@nb.njit(**JIT)
def _signals(out_sig, i, e0, n, sc, ub):
    """(ρ, ζ, d, Ω, u_applied) at the start of the step (first stage of the first substep)."""
    for e in range(n):
        ee = e0 + e
        out_sig[i, 0, ee] = sc[0, e]
        out_sig[i, 1, ee] = sc[1, e]
        out_sig[i, 2, ee] = sc[2, e]
        out_sig[i, 3, ee] = sc[3, e]
        out_sig[i, 4, ee] = sc[0, e] * (sc[2, e] * ub[e] + sc[3, e]) + sc[1, e]


# ------------------------------------------------------------------------------ small batches
@nb.njit(inline="always", **JIT)
def _trig(a, exact, cos):
    if cos:
        return cos_checked(a) if exact else fcos(a)
    return sin_checked(a) if exact else fsin(a)


@nb.njit(inline="always", **JIT)
def _rhs_one(p, gain, bias, chgain, inj, e, i, x, out, u, t, tw, exact, sig):
    """ẋ of follower i of env e (AoS rows, one env at a time): the same operations, in the
    same order, as the block kernel's, so both give the same bits."""
    m = x.shape[0]
    for k in range(m):
        s = 0.0
        for q in range(p.codes.shape[2]):
            c = p.codes[i, k, q]
            if c == 0:
                continue
            coef, fr = p.terms[i, k, q, 0], p.terms[i, k, q, 1]
            xj = x[int(p.terms[i, k, q, 2])]
            if c == CODE_X_SIN:
                s += coef * xj * _trig(fr * xj, exact, False)
            elif c == CODE_X_COS:
                s += coef * xj * _trig(fr * xj, exact, True)
            elif c == CODE_LINEAR:
                s += coef * xj
            elif c == CODE_SIN:
                s += coef * _trig(fr * xj, exact, False)
            elif c == CODE_CUBIC:
                s += coef * xj * xj * xj
            elif c == CODE_TANH:
                s += coef * math.tanh(fr * xj)
        for q in range(p.dist.shape[2]):
            a = p.dist[i, k, q, 0]
            if a != 0.0:
                s += a * _trig(p.dist[i, k, q, 1] * t + p.dist[i, k, q, 2], exact, False)
        out[k] = x[k + 1] + s if k < m - 1 else s
    rho, zeta, d, om = 1.0, 0.0, 1.0, 0.0
    x1 = x[0]
    for q in range(gain.shape[2]):  # direct indexing: no array views in the inner loops
        v = gain[e, i, q, 0] + gain[e, i, q, 5] * (t - gain[e, i, q, 7])
        arg = gain[e, i, q, 2] * x1 + gain[e, i, q, 3] * t + gain[e, i, q, 4]
        v += gain[e, i, q, 1] * _trig(arg, exact, False)
        v = max(gain[e, i, q, 6], v)
        rho *= v if in_window(gain[e, i, q, 7], gain[e, i, q, 8], tw) else 1.0
    for q in range(bias.shape[2]):
        z = bias[e, i, q, 1] * _trig(bias[e, i, q, 2] * t + bias[e, i, q, 3], exact, True)
        inside = in_window(bias[e, i, q, 4], bias[e, i, q, 5], tw)
        zeta += bias[e, i, q, 0] if inside else 0.0
        zeta += z if inside else 0.0
    for q in range(chgain.shape[2]):
        inside = in_window(chgain[e, i, q, 2], chgain[e, i, q, 3], tw)
        d *= chgain[e, i, q, 1] if inside else chgain[e, i, q, 0]
    for q in range(inj.shape[2]):
        arg = inj[e, i, q, 1] * t + inj[e, i, q, 2] * x1 + inj[e, i, q, 3]
        w = inj[e, i, q, 0] * _trig(arg, exact, False)
        om += w if in_window(inj[e, i, q, 4], inj[e, i, q, 5], tw) else 0.0
    out[m - 1] += rho * (d * u + om) + zeta
    sig[0], sig[1], sig[2], sig[3] = rho, zeta, d, om


@nb.njit(inline="always", **JIT)
def _signals_one(out_sig, e, i, sig, ui):
    """(ρ, ζ, d, Ω, u_applied) of follower i of env e at the start of the step."""
    for j in range(4):
        out_sig[e, i, j] = sig[j]
    out_sig[e, i, 4] = sig[0] * (sig[2] * ui + sig[3]) + sig[1]


@nb.njit(**JIT)
def _small(x, u, t0, h, n_sub, rk4, p, gain, bias, chgain, inj, active, out_x, out_sig,
           time_exact):  # fmt: skip
    """The kernel for a few envs, state ``(E, N, m)`` and rows env first (no transposes, no
    vector-loop set-up per call: ~3x faster than the block kernel at E = 1)."""
    n_env, n_agents, m = x.shape
    limit = FAST_RANGE / p.x_scale
    xs, tmp, acc, kk = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    sig = np.empty(4)
    for e in range(n_env):
        for i in range(n_agents):
            for k in range(m):
                xs[k] = x[e, i, k]
            ui = u[e, i]
            for s in range(n_sub):
                ts = t0[e] + s * h
                tw = ts + 0.5 * h
                big = 0.0
                for k in range(m):
                    big = max(big, abs(xs[k]))
                # a frozen diverged env keeps the fast path (its block twin does the same)
                exact = (time_exact or not (big <= limit)) if active[e] else time_exact
                if rk4:
                    for k in range(m):
                        acc[k] = 0.0
                        tmp[k] = xs[k]
                    for stage in range(4):
                        _rhs_one(p, gain, bias, chgain, inj, e, i, tmp, kk, ui,
                                 ts + h * _C[stage], tw, exact, sig)  # fmt: skip
                        if s == 0 and stage == 0:
                            _signals_one(out_sig, e, i, sig, ui)
                        nxt = h * _A[stage] if stage < 3 else 0.0
                        for k in range(m):
                            acc[k] += _W[stage] * kk[k]
                            tmp[k] = xs[k] + nxt * kk[k]
                    for k in range(m):
                        xs[k] += h / 6.0 * acc[k]
                else:
                    _rhs_one(p, gain, bias, chgain, inj, e, i, xs, kk, ui, ts, tw, exact, sig)
                    if s == 0:
                        _signals_one(out_sig, e, i, sig, ui)
                    for k in range(m):
                        xs[k] += h * kk[k]
            for k in range(m):
                out_x[e, i, k] = xs[k] if active[e] else x[e, i, k]


#: batches below this many envs use :func:`_small` (measured: the block kernel's per-call set-up
#: dominates there)
SMALL_MAX_ENVS = 8


def control_step_small(x, u, t0, h, n_sub, rk4, params: KernelParams, rows, active):
    """:func:`control_step` for a few envs on the core's own layout: ``x`` ``(E, N, m)``,
    ``u`` ``(E, N)``, ``rows`` = (gain, bias, chgain, inj) env first. Returns ``(x_new (E, N,
    m), signals (E, N, 5))``."""
    out_x = np.empty_like(x)
    out_sig = np.empty((x.shape[0], x.shape[1], 5))
    _small(x, u, t0, h, n_sub, rk4, params, *rows, active, out_x, out_sig, params.time_exact)
    return out_x, out_sig


# ------------------------------------------------------------------------------ entry points
@nb.njit(**JIT)
def _serial(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, time_exact):
    n_env = x.shape[2]
    for b in range((n_env + BLOCK - 1) // BLOCK):
        e0 = b * BLOCK
        _block(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, e0, min(e0 + BLOCK, n_env),
               time_exact)  # fmt: skip


@nb.njit(parallel=True, **JIT)
def _parallel(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, time_exact):
    n_env = x.shape[2]
    for b in nb.prange((n_env + BLOCK - 1) // BLOCK):
        e0 = b * BLOCK
        _block(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, e0, min(e0 + BLOCK, n_env),
               time_exact)  # fmt: skip


def control_step(x, u, t0, h, n_sub, rk4, params: KernelParams, active):
    """Advance ``x`` ``(N, m, E)`` by ``n_sub`` substeps of length ``h`` under commanded ``u``
    ``(N, E)`` from times ``t0`` ``(E,)``; envs with ``active[e] == False`` are copied.
    Returns ``(x_new (N, m, E), signals (N, 5, E))``, the signals being (ρ, ζ, d, Ω, u_applied)
    at the start of the step."""
    out_x = np.empty_like(x)
    out_sig = np.empty((x.shape[0], 5, x.shape[2]))
    fn = dispatch(_serial, _parallel, x.shape[2])
    fn(x, u, t0, h, n_sub, rk4, params, active, out_x, out_sig, params.time_exact)
    return out_x, out_sig


def warm_up() -> None:
    """Compile the kernel (cached on disk after the first run)."""
    e, n, m = 1, 1, 2
    z = np.zeros
    p = make_params(z((n, m, 1), np.int64), z((n, m, 1, 3)), z((n, m, 1, 3)), z((e, n, 1, 9)),
                    z((e, n, 1, 6)), z((e, n, 1, 4)), z((e, n, 1, 6)))  # fmt: skip
    control_step(z((n, m, e)), z((n, e)), z(e), 0.001, 1, True, p, np.ones(e, bool))
    rows = (z((e, n, 1, 9)), z((e, n, 1, 6)), z((e, n, 1, 4)), z((e, n, 1, 6)))
    control_step_small(z((e, n, m)), z((e, n)), z(e), 0.001, 1, True, p, rows, np.ones(e, bool))
