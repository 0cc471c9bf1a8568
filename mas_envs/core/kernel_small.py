"""The integration kernel for a single env (below :data:`BLOCK_MIN_ENVS`): one env at a time on
the core's own layout — state ``(E, N, m)``, per-env rows env first — with no transposes and no
vector-loop set-up per call (faster than the block kernel at E = 1 only).

It evaluates docs/model.md §2, steps 4-6 (eqs. 2.1, 2.3, 2.4) with the same term functions
(:mod:`mas_envs.core.terms`), in the same order, as the block kernel
(:mod:`mas_envs.core.kernel`), so both give the same bits (``tests/test_kernel.py``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mas_envs.core.fastmath import FAST_RANGE, cos_checked, fcos, fsin, sin_checked
from mas_envs.core.jit import JIT, plain
from mas_envs.core.kernel_params import FollowerParams, KernelParams
from mas_envs.core.plant import (
    CODE_SIN,
    CODE_TANH,
    CODE_X_COS,
    CODE_X_SIN,
)
from mas_envs.core.tableau import DEN, MAX_STAGES, STAGES, A, C, W
from mas_envs.core.terms import (
    B_AMP,
    B_END,
    B_FREQ,
    B_OFFSET,
    B_ONSET,
    B_PHASE,
    C_END,
    C_INSIDE,
    C_ONSET,
    C_OUTSIDE,
    D_AMP,
    D_FREQ,
    D_PHASE,
    G_AMP,
    G_BASE,
    G_END,
    G_FLOOR,
    G_FREQ,
    G_ONSET,
    G_PHASE,
    G_RATE,
    G_STATE_COEF,
    J_AMP,
    J_END,
    J_FREQ,
    J_ONSET,
    J_PHASE,
    J_STATE_COEF,
    P_COEF,
    P_FREQ,
    P_INPUT,
    SIG_U_APPLIED,
    applied,
    bias_add,
    gain_arg,
    gain_term,
    injection_arg,
    plant_term,
)  # fmt: skip
from mas_envs.core.windowed import in_window_jit as in_window


@nb.njit(inline="always", **JIT)
def _trig(a, exact, cos):
    if cos:
        return cos_checked(a) if exact else fcos(a)
    return sin_checked(a) if exact else fsin(a)


@nb.njit(**JIT)  # called, not inlined: one copy for both integrators' call sites
def _rhs_one(p, gain, bias, chgain, inj, e, i, x, out, u, t, tw, exact, sig):
    """ẋ of follower i of env e (AoS rows, one env at a time): the same term functions, in the
    same order, as the block kernel's, so both give the same bits."""
    m = x.shape[0]
    for k in range(m):
        s = 0.0
        for q in range(p.codes.shape[2]):
            c = p.codes[i, k, q]
            if c == 0:
                continue
            fr = p.terms[i, k, q, P_FREQ]
            xj = x[int(p.terms[i, k, q, P_INPUT])]
            if c == CODE_X_SIN or c == CODE_SIN:
                trig = _trig(fr * xj, exact, False)
            elif c == CODE_X_COS:
                trig = _trig(fr * xj, exact, True)
            elif c == CODE_TANH:
                trig = math.tanh(fr * xj)
            else:
                trig = 0.0
            s += plant_term(c, p.terms[i, k, q, P_COEF], xj, trig)
        for q in range(p.dist.shape[2]):
            a = p.dist[i, k, q, D_AMP]
            if a != 0.0:
                s += a * _trig(p.dist[i, k, q, D_FREQ] * t + p.dist[i, k, q, D_PHASE], exact,
                               False)  # fmt: skip
        out[k] = x[k + 1] + s if k < m - 1 else s
    rho, zeta, d, om = 1.0, 0.0, 1.0, 0.0
    x1 = x[0]
    for q in range(gain.shape[2]):  # direct indexing: no array views in the inner loops
        if not p.gain_on[i, q]:
            continue
        arg = gain_arg(gain[e, i, q, G_STATE_COEF], gain[e, i, q, G_FREQ],
                       gain[e, i, q, G_PHASE], x1, t)  # fmt: skip
        v = gain_term(gain[e, i, q, G_BASE], gain[e, i, q, G_AMP], gain[e, i, q, G_RATE],
                      gain[e, i, q, G_FLOOR], gain[e, i, q, G_ONSET], t,
                      _trig(arg, exact, False))  # fmt: skip
        rho *= v if in_window(gain[e, i, q, G_ONSET], gain[e, i, q, G_END], tw) else 1.0
    for q in range(bias.shape[2]):
        if not p.bias_on[i, q]:
            continue
        c = _trig(bias[e, i, q, B_FREQ] * t + bias[e, i, q, B_PHASE], exact, True)
        inside = in_window(bias[e, i, q, B_ONSET], bias[e, i, q, B_END], tw)
        zeta = bias_add(zeta, bias[e, i, q, B_OFFSET], bias[e, i, q, B_AMP], c, inside)
    for q in range(chgain.shape[2]):
        if not p.chgain_on[i, q]:
            continue
        inside = in_window(chgain[e, i, q, C_ONSET], chgain[e, i, q, C_END], tw)
        d *= chgain[e, i, q, C_INSIDE] if inside else chgain[e, i, q, C_OUTSIDE]
    for q in range(inj.shape[2]):
        if not p.inj_on[i, q]:
            continue
        arg = injection_arg(inj[e, i, q, J_FREQ], inj[e, i, q, J_STATE_COEF],
                            inj[e, i, q, J_PHASE], x1, t)  # fmt: skip
        w = inj[e, i, q, J_AMP] * _trig(arg, exact, False)
        om += w if in_window(inj[e, i, q, J_ONSET], inj[e, i, q, J_END], tw) else 0.0
    out[m - 1] += applied(rho, zeta, d, om, u)
    sig[0], sig[1], sig[2], sig[3] = rho, zeta, d, om


@nb.njit(inline="always", **JIT)
def _signals_one(out_sig, e, i, sig, ui):
    """(ρ, ζ, d, Ω, u_applied) of follower i of env e at the start of the step."""
    for j in range(4):
        out_sig[e, i, j] = sig[j]
    out_sig[e, i, SIG_U_APPLIED] = applied(sig[0], sig[1], sig[2], sig[3], ui)


@nb.njit(**JIT)
def _small(x, u, t0, h, n_sub, method, follower, gain, bias, chgain, inj, active, out_x, out_sig,
           time_exact):  # fmt: skip
    """The kernel for a single env (any batch works): state ``(E, N, m)`` and rows env first,
    no transposes and no vector-loop set-up per call (the faster of the two for one env).
    ``follower`` is a :class:`FollowerParams` as a plain tuple
    (:func:`mas_envs.core.jit.plain`)."""
    p = FollowerParams(*follower)
    n_env, n_agents, m = x.shape
    limit = FAST_RANGE / p.x_scale
    xs, tmp, acc, kk = np.empty(m), np.empty(m), np.empty(m), np.empty((MAX_STAGES, m))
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
                for stage in range(STAGES[method]):
                    if stage == 0:
                        arg = xs
                    else:
                        arg = tmp
                        for k in range(m):
                            tmp[k] = xs[k]
                        for j in range(stage):
                            a = A[method, stage, j]
                            if a != 0.0:
                                ha = h * a
                                for k in range(m):
                                    tmp[k] += ha * kk[j, k]
                    _rhs_one(p, gain, bias, chgain, inj, e, i, arg, kk[stage], ui,
                             ts + h * C[method, stage], tw, exact, sig)  # fmt: skip
                    if s == 0 and stage == 0:
                        _signals_one(out_sig, e, i, sig, ui)
                for k in range(m):
                    acc[k] = 0.0
                for stage in range(STAGES[method]):
                    w = W[method, stage]
                    if w != 0.0:
                        for k in range(m):
                            acc[k] += w * kk[stage, k]
                hd = h / DEN[method]
                for k in range(m):
                    xs[k] += hd * acc[k]
            for k in range(m):
                out_x[e, i, k] = xs[k] if active[e] else x[e, i, k]


#: batches of at least this many envs take the block kernel; a single env
#: :func:`control_step_small` (measured on paper-fault-attack, one thread: 19.8 against 24.2 µs
#: at E = 1; from E = 2 the block kernel, whose vector runs over every follower of every env,
#: is faster: 26.7 against 39.3 µs at E = 2, 36.5 against 116 µs at E = 8)
BLOCK_MIN_ENVS = 2


def control_step_small(x, u, t0, h, n_sub, method, params: KernelParams, rows, active):
    """:func:`control_step` env by env on the core's own layout: ``x`` ``(E, N, m)``,
    ``u`` ``(E, N)``, ``rows`` = (gain, bias, chgain, inj) env first. Returns ``(x_new (E, N,
    m), signals (E, N, 5))``."""
    out_x = np.empty_like(x)
    out_sig = np.empty((x.shape[0], x.shape[1], 5))
    _small(x, u, t0, h, n_sub, method, plain(params.follower), *rows, active, out_x, out_sig,
           params.time_exact)  # fmt: skip
    return out_x, out_sig
