"""The integration kernel: one control step for every (env, follower), compiled with numba.

Implements the signal path of docs/model.md §2, steps 4-6, per follower i and substep:

    ũ_i     = d_i(t)·u_i + Ω_i(x_i, t)                   control-channel deception, eq. (2.3)
    u_i^app = ρ_i(x_i, t)·ũ_i + ζ_i(t)                  actuator fault, eq. (2.4)
    ẋ_ik    = x_i,k+1 + f_ik(x_i) + w_ik(t)  (k < m),   ẋ_im = f_im(x_i) + u_i^app + w_im(t)   eq. (2.1)

with the commanded ``u_i`` held over the control step (zero-order hold) and ρ, ζ, d, Ω, w
evaluated at every RK4 stage (or Euler substep). Windows (fault / attack onset and end) follow
the one rule, :func:`mas_envs.core.windowed.in_window`, tested at the midpoint of each substep.

Layout: states ``(E, N, m)`` as the core keeps them (each block reads them once into
env-innermost scratch and writes them back once), per-env parameter rows ``(N, K, width, E)``
(structure of arrays, env axis last and innermost). Every loop over envs is branch-free — the term kind, the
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

from mas_envs.core.attacks import CHANNEL_GAIN_NEUTRAL, INJECTION_NEUTRAL
from mas_envs.core.fastmath import FAST_RANGE, cos_checked, fcos, fsin, sin_checked
from mas_envs.core.faults import BIAS_NEUTRAL, GAIN_NEUTRAL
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
    SIG_D,
    SIG_OMEGA,
    SIG_RHO,
    SIG_U_APPLIED,
    SIG_ZETA,
    applied,
    bias_add,
    gain_arg,
    gain_term,
    injection_arg,
    plant_term,
)  # fmt: skip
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


# ------------------------------------------------------------------------------ right-hand side
@nb.njit(**JIT)
def _vsin(a, n, exact):
    """``a[:n]`` replaced by its sine: the branch-free fast version (vectorised), or the
    libm-checked one with ``exact``. One compiled copy of the loops, called by every term of
    the right-hand side (not inlined at each: that multiplied the compile time)."""
    if exact:
        for e in range(n):
            a[e] = sin_checked(a[e])
    else:
        for e in range(n):
            a[e] = fsin(a[e])


@nb.njit(**JIT)
def _vcos(a, n, exact):
    """:func:`_vsin` for the cosine."""
    if exact:
        for e in range(n):
            a[e] = cos_checked(a[e])
    else:
        for e in range(n):
            a[e] = fcos(a[e])


@nb.njit(inline="always", **JIT)
def _plant_terms(p, i, k, xs, tc, n, sc, tr, exact):
    """``sc[4, :n] += f_ik(x) + w_ik(t)`` for the block's envs (one pass per term; ``tr`` the
    sin/cos scratch)."""
    for q in range(p.codes.shape[2]):
        c = p.codes[i, k, q]
        if c == 0:
            continue
        coef = p.terms[i, k, q, P_COEF]
        fr = p.terms[i, k, q, P_FREQ]
        j = int(p.terms[i, k, q, P_INPUT])
        if c == CODE_X_SIN or c == CODE_SIN or c == CODE_X_COS:
            for e in range(n):
                tr[e] = fr * xs[j, e]
            if c == CODE_X_COS:
                _vcos(tr, n, exact)
            else:
                _vsin(tr, n, exact)
        if c == CODE_X_SIN:
            for e in range(n):
                sc[4, e] += plant_term(CODE_X_SIN, coef, xs[j, e], tr[e])
        elif c == CODE_X_COS:
            for e in range(n):
                sc[4, e] += plant_term(CODE_X_COS, coef, xs[j, e], tr[e])
        elif c == CODE_LINEAR:
            for e in range(n):
                sc[4, e] += plant_term(CODE_LINEAR, coef, xs[j, e], 0.0)
        elif c == CODE_SIN:
            for e in range(n):
                sc[4, e] += plant_term(CODE_SIN, coef, xs[j, e], tr[e])
        elif c == CODE_CUBIC:
            for e in range(n):
                sc[4, e] += plant_term(CODE_CUBIC, coef, xs[j, e], 0.0)
        elif c == CODE_TANH:
            for e in range(n):
                sc[4, e] += plant_term(CODE_TANH, coef, xs[j, e], math.tanh(fr * xs[j, e]))
    for q in range(p.dist.shape[2]):
        a = p.dist[i, k, q, D_AMP]
        if a != 0.0:
            w, ph = p.dist[i, k, q, D_FREQ], p.dist[i, k, q, D_PHASE]
            for e in range(n):
                tr[e] = w * tc[e] + ph
            _vsin(tr, n, exact)
            for e in range(n):
                sc[4, e] += a * tr[e]


@nb.njit(inline="always", **JIT)
def _actuator(p, i, xs, tc, tw, e0, n, sc, tr, exact):
    """ρ_i, ζ_i (eq. 2.4) and d_i, Ω_i (eq. 2.3) of the block's envs at stage time ``tc``
    (windows tested at ``tw``)."""
    for e in range(n):
        sc[0, e] = 1.0
        sc[1, e] = 0.0
        sc[2, e] = 1.0
        sc[3, e] = 0.0
    g, b, cg, ij = p.gain, p.bias, p.chgain, p.inj
    for q in range(g.shape[1]):
        if not p.gain_on[i, q]:
            continue
        for e in range(n):
            ee = e0 + e
            tr[e] = gain_arg(g[i, q, G_STATE_COEF, ee], g[i, q, G_FREQ, ee],
                             g[i, q, G_PHASE, ee], xs[0, e], tc[e])  # fmt: skip
        _vsin(tr, n, exact)
        for e in range(n):
            ee = e0 + e
            v = gain_term(g[i, q, G_BASE, ee], g[i, q, G_AMP, ee], g[i, q, G_RATE, ee],
                          g[i, q, G_FLOOR, ee], g[i, q, G_ONSET, ee], tc[e], tr[e])  # fmt: skip
            inside = in_window(g[i, q, G_ONSET, ee], g[i, q, G_END, ee], tw[e])
            sc[0, e] *= v if inside else 1.0
    for q in range(b.shape[1]):
        if not p.bias_on[i, q]:
            continue
        for e in range(n):
            tr[e] = b[i, q, B_FREQ, e0 + e] * tc[e] + b[i, q, B_PHASE, e0 + e]
        _vcos(tr, n, exact)
        for e in range(n):
            ee = e0 + e
            inside = in_window(b[i, q, B_ONSET, ee], b[i, q, B_END, ee], tw[e])
            sc[1, e] = bias_add(sc[1, e], b[i, q, B_OFFSET, ee], b[i, q, B_AMP, ee], tr[e], inside)
    for q in range(cg.shape[1]):
        if not p.chgain_on[i, q]:
            continue
        for e in range(n):
            ee = e0 + e
            inside = in_window(cg[i, q, C_ONSET, ee], cg[i, q, C_END, ee], tw[e])
            sc[2, e] *= cg[i, q, C_INSIDE, ee] if inside else cg[i, q, C_OUTSIDE, ee]
    for q in range(ij.shape[1]):
        if not p.inj_on[i, q]:
            continue
        for e in range(n):
            ee = e0 + e
            tr[e] = injection_arg(ij[i, q, J_FREQ, ee], ij[i, q, J_STATE_COEF, ee],
                                  ij[i, q, J_PHASE, ee], xs[0, e], tc[e])  # fmt: skip
        _vsin(tr, n, exact)
        for e in range(n):
            ee = e0 + e
            w = ij[i, q, J_AMP, ee] * tr[e]
            inside = in_window(ij[i, q, J_ONSET, ee], ij[i, q, J_END, ee], tw[e])
            sc[3, e] += w if inside else 0.0


@nb.njit(**JIT)  # called, not inlined: compiled once, not at every call site
def _deriv(p, i, xs, tc, tw, e0, n, u, kk, sc, tr, exact):
    """``kk[k, :n]`` = ẋ_ik for the block (eq. 2.1 with the actuator path of eq. 2.3-2.4);
    ``sc`` ``(5, n)`` scratch receives (ρ, ζ, d, Ω) and the plant terms, ``tr`` ``(n,)`` the
    sin/cos; ``exact``: libm-checked sin/cos (a block outside the fast range), else fast."""
    m = xs.shape[0]
    for k in range(m):
        for e in range(n):
            sc[4, e] = 0.0
        _plant_terms(p, i, k, xs, tc, n, sc, tr, exact)
        if k < m - 1:
            for e in range(n):
                kk[k, e] = xs[k + 1, e] + sc[4, e]
        else:
            for e in range(n):
                kk[k, e] = sc[4, e]
    _actuator(p, i, xs, tc, tw, e0, n, sc, tr, exact)
    for e in range(n):
        kk[m - 1, e] += applied(sc[0, e], sc[1, e], sc[2, e], sc[3, e], u[e])


# ------------------------------------------------------------------------------ one block
@nb.njit(**JIT)
def _blocks(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, b0, b1, time_exact):
    """Blocks ``b0 … b1-1`` of :data:`BLOCK` envs: each block's state ``(E, N, m)`` read once
    into env-innermost scratch, integrated there, written back once (the transposes happen
    here, not in numpy around the call). The serial entry point itself (a wrapper around it
    would re-optimise all of its code once more when compiled)."""
    n_env, n_agents, m = x.shape
    nb_ = min(BLOCK, n_env)
    xs = np.empty((m, nb_))
    tmp = np.empty((m, nb_))
    acc = np.empty((m, nb_))
    kk = np.empty((m, nb_))
    sc = np.empty((5, nb_))
    tr = np.empty(nb_)
    ub = np.empty(nb_)
    tc = np.empty(nb_)
    tw = np.empty(nb_)
    limit = FAST_RANGE / p.x_scale
    for blk in range(b0, b1):
        e0 = blk * BLOCK
        n = min(e0 + BLOCK, n_env) - e0
        _one_block(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, e0, n, time_exact, xs,
                   tmp, acc, kk, sc, tr, ub, tc, tw, limit)  # fmt: skip


@nb.njit(inline="always", **JIT)
def _one_block(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, e0, n, time_exact, xs, tmp,
               acc, kk, sc, tr, ub, tc, tw, limit):  # fmt: skip
    """Envs ``e0 … e0+n-1`` of :func:`_blocks` (scratch arrays given)."""
    n_agents, m = x.shape[1], x.shape[2]
    for i in range(n_agents):
        for e in range(n):
            for k in range(m):
                xs[k, e] = x[e0 + e, i, k]
            ub[e] = u[e0 + e, i]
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
                    _deriv(p, i, tmp, tc, tw, e0, n, ub, kk, sc, tr, exact)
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
                _deriv(p, i, xs, tc, tw, e0, n, ub, kk, sc, tr, exact)
                if s == 0:
                    _signals(out_sig, i, e0, n, sc, ub)
                for k in range(m):
                    for e in range(n):
                        xs[k, e] += h * kk[k, e]
        for e in range(n):
            ee = e0 + e
            for k in range(m):
                out_x[ee, i, k] = xs[k, e] if active[ee] else x[ee, i, k]


@nb.njit(inline="always", **JIT)
def _signals(out_sig, i, e0, n, sc, ub):
    """(ρ, ζ, d, Ω, u_applied) at the start of the step (first stage of the first substep)."""
    for e in range(n):
        ee = e0 + e
        out_sig[ee, i, SIG_RHO] = sc[0, e]
        out_sig[ee, i, SIG_ZETA] = sc[1, e]
        out_sig[ee, i, SIG_D] = sc[2, e]
        out_sig[ee, i, SIG_OMEGA] = sc[3, e]
        out_sig[ee, i, SIG_U_APPLIED] = applied(sc[0, e], sc[1, e], sc[2, e], sc[3, e], ub[e])


# ------------------------------------------------------------------------------ small batches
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


#: batches of at least this many envs take the block kernel; smaller ones
#: :func:`control_step_small` (measured: the block kernel's per-call set-up dominates there)
BLOCK_MIN_ENVS = 8


def control_step_small(x, u, t0, h, n_sub, rk4, params: KernelParams, rows, active):
    """:func:`control_step` for a few envs on the core's own layout: ``x`` ``(E, N, m)``,
    ``u`` ``(E, N)``, ``rows`` = (gain, bias, chgain, inj) env first. Returns ``(x_new (E, N,
    m), signals (E, N, 5))``."""
    out_x = np.empty_like(x)
    out_sig = np.empty((x.shape[0], x.shape[1], 5))
    _small(x, u, t0, h, n_sub, rk4, params, *rows, active, out_x, out_sig, params.time_exact)
    return out_x, out_sig


# ------------------------------------------------------------------------------ entry points
@nb.njit(parallel=True, **JIT)
def _parallel(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, b0, b1, time_exact):
    for b in nb.prange(b0, b1):
        _blocks(x, u, t0, h, n_sub, rk4, p, active, out_x, out_sig, b, b + 1, time_exact)


def control_step(x, u, t0, h, n_sub, rk4, params: KernelParams, active):
    """Advance ``x`` ``(E, N, m)`` by ``n_sub`` substeps of length ``h`` under commanded ``u``
    ``(E, N)`` from times ``t0`` ``(E,)``; envs with ``active[e] == False`` are copied.
    Returns ``(x_new (E, N, m), signals (E, N, 5))``, the signals being (ρ, ζ, d, Ω,
    u_applied) at the start of the step."""
    out_x = np.empty_like(x)
    out_sig = np.empty((x.shape[0], x.shape[1], 5))
    fn = dispatch(_blocks, _parallel, x.shape[0])
    n_blocks = (x.shape[0] + BLOCK - 1) // BLOCK
    fn(x, u, t0, h, n_sub, rk4, params, active, out_x, out_sig, 0, n_blocks, params.time_exact)
    return out_x, out_sig


def warm_up() -> None:
    """Compile the kernel (cached on disk after the first run)."""
    e, n, m = 1, 1, 2
    z = np.zeros
    p = make_params(z((n, m, 1), np.int64), z((n, m, 1, 3)), z((n, m, 1, 3)), z((e, n, 1, 9)),
                    z((e, n, 1, 6)), z((e, n, 1, 4)), z((e, n, 1, 6)))  # fmt: skip
    control_step(z((e, n, m)), z((e, n)), z(e), 0.001, 1, True, p, np.ones(e, bool))
    rows = (z((e, n, 1, 9)), z((e, n, 1, 6)), z((e, n, 1, 4)), z((e, n, 1, 6)))
    control_step_small(z((e, n, m)), z((e, n)), z(e), 0.001, 1, True, p, rows, np.ones(e, bool))
