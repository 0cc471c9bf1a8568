"""The block integration kernel: one control step for every (env, follower), compiled with numba.

Implements the signal path of docs/model.md §2, steps 4-6, per follower i and substep:

    ũ_i     = d_i(t)·u_i + Ω_i(x_i, t)                   control-channel deception, eq. (2.3)
    u_i^app = ρ_i(x_i, t)·ũ_i + ζ_i(t)                  actuator fault, eq. (2.4)
    ẋ_ik    = x_i,k+1 + f_ik(x_i) + w_ik(t)  (k < m),   ẋ_im = f_im(x_i) + u_i^app + w_im(t)   eq. (2.1)

with the commanded ``u_i`` held over the control step (zero-order hold) and ρ, ζ, d, Ω, w
evaluated at every stage of the integrator's tableau (``method``: the code of
:mod:`mas_envs.core.tableau`). Windows (fault / attack onset and end) follow the one rule,
:func:`mas_envs.core.windowed.in_window`, tested at the midpoint of each substep.

Layout: states ``(E, N, m)`` as the core keeps them (each block gathers its slots' states
once into slot-innermost scratch and scatters them back once); a *slot* is one (follower, env)
pair, and the slots of followers with the same structure form one vector axis
(:mod:`mas_envs.core.kernel_params`: per-slot parameter rows ``(K, width, S)``, structure of
arrays, slot axis last and innermost). Every loop over slots is branch-free — the term kind,
the number of terms and the stage are the same for the whole block, window tests are selects
and sin/cos are :mod:`mas_envs.core.fastmath` — so LLVM vectorises it. Slots are processed in
blocks of ``BLOCK`` (cache-sized), spread over threads for large batches. A substep whose state arguments
leave the fast sin/cos range (only a state that has already diverged by orders of magnitude)
falls back to libm for its block.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mas_envs.core.fastmath import FAST_RANGE, cos_checked, fcos, fsin, sin_checked
from mas_envs.core.jit import JIT, dispatch, plain
from mas_envs.core.kernel_params import BLOCK, KernelParams, SlotParams, make_params
from mas_envs.core.plant import (
    CODE_CUBIC,
    CODE_LINEAR,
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
def _plant_terms(p, g, k, xs, tc, s0, n, sc, tr, exact):
    """``sc[4, :n] += f_ik(x) + w_ik(t)`` for the block's slots (one pass per term; ``tr`` the
    sin/cos scratch; ``g`` the block's follower group, ``s0`` its first slot)."""
    sp, sd = p.s_plant, p.s_dist
    for q in range(p.g_codes.shape[2]):
        c = p.g_codes[g, k, q]
        if c == 0:
            continue
        j = p.g_input[g, k, q]
        if c == CODE_X_SIN or c == CODE_SIN or c == CODE_X_COS:
            for e in range(n):
                tr[e] = sp[k, q, 1, s0 + e] * xs[j, e]
            if c == CODE_X_COS:
                _vcos(tr, n, exact)
            else:
                _vsin(tr, n, exact)
        if c == CODE_X_SIN:
            for e in range(n):
                sc[4, e] += plant_term(CODE_X_SIN, sp[k, q, 0, s0 + e], xs[j, e], tr[e])
        elif c == CODE_X_COS:
            for e in range(n):
                sc[4, e] += plant_term(CODE_X_COS, sp[k, q, 0, s0 + e], xs[j, e], tr[e])
        elif c == CODE_LINEAR:
            for e in range(n):
                sc[4, e] += plant_term(CODE_LINEAR, sp[k, q, 0, s0 + e], xs[j, e], 0.0)
        elif c == CODE_SIN:
            for e in range(n):
                sc[4, e] += plant_term(CODE_SIN, sp[k, q, 0, s0 + e], xs[j, e], tr[e])
        elif c == CODE_CUBIC:
            for e in range(n):
                sc[4, e] += plant_term(CODE_CUBIC, sp[k, q, 0, s0 + e], xs[j, e], 0.0)
        elif c == CODE_TANH:
            for e in range(n):
                sc[4, e] += plant_term(CODE_TANH, sp[k, q, 0, s0 + e], xs[j, e],
                                       math.tanh(sp[k, q, 1, s0 + e] * xs[j, e]))  # fmt: skip
    for q in range(p.g_dist_on.shape[2]):
        if p.g_dist_on[g, k, q]:
            for e in range(n):
                tr[e] = sd[k, q, D_FREQ, s0 + e] * tc[e] + sd[k, q, D_PHASE, s0 + e]
            _vsin(tr, n, exact)
            for e in range(n):
                sc[4, e] += sd[k, q, D_AMP, s0 + e] * tr[e]


@nb.njit(inline="always", **JIT)
def _actuator(p, g, xs, tc, tw, s0, n, sc, tr, exact):
    """ρ, ζ (eq. 2.4) and d, Ω (eq. 2.3) of the block's slots at stage time ``tc`` (windows
    tested at ``tw``)."""
    for e in range(n):
        sc[0, e] = 1.0
        sc[1, e] = 0.0
        sc[2, e] = 1.0
        sc[3, e] = 0.0
    ga, b, cg, ij = p.gain, p.bias, p.chgain, p.inj
    for q in range(ga.shape[0]):
        if not p.g_gain_on[g, q]:
            continue
        for e in range(n):
            ee = s0 + e
            tr[e] = gain_arg(ga[q, G_STATE_COEF, ee], ga[q, G_FREQ, ee], ga[q, G_PHASE, ee],
                             xs[0, e], tc[e])  # fmt: skip
        _vsin(tr, n, exact)
        for e in range(n):
            ee = s0 + e
            v = gain_term(ga[q, G_BASE, ee], ga[q, G_AMP, ee], ga[q, G_RATE, ee],
                          ga[q, G_FLOOR, ee], ga[q, G_ONSET, ee], tc[e], tr[e])  # fmt: skip
            inside = in_window(ga[q, G_ONSET, ee], ga[q, G_END, ee], tw[e])
            sc[0, e] *= v if inside else 1.0
    for q in range(b.shape[0]):
        if not p.g_bias_on[g, q]:
            continue
        for e in range(n):
            tr[e] = b[q, B_FREQ, s0 + e] * tc[e] + b[q, B_PHASE, s0 + e]
        _vcos(tr, n, exact)
        for e in range(n):
            ee = s0 + e
            inside = in_window(b[q, B_ONSET, ee], b[q, B_END, ee], tw[e])
            sc[1, e] = bias_add(sc[1, e], b[q, B_OFFSET, ee], b[q, B_AMP, ee], tr[e], inside)
    for q in range(cg.shape[0]):
        if not p.g_chgain_on[g, q]:
            continue
        for e in range(n):
            ee = s0 + e
            inside = in_window(cg[q, C_ONSET, ee], cg[q, C_END, ee], tw[e])
            sc[2, e] *= cg[q, C_INSIDE, ee] if inside else cg[q, C_OUTSIDE, ee]
    for q in range(ij.shape[0]):
        if not p.g_inj_on[g, q]:
            continue
        for e in range(n):
            ee = s0 + e
            tr[e] = injection_arg(ij[q, J_FREQ, ee], ij[q, J_STATE_COEF, ee],
                                  ij[q, J_PHASE, ee], xs[0, e], tc[e])  # fmt: skip
        _vsin(tr, n, exact)
        for e in range(n):
            ee = s0 + e
            w = ij[q, J_AMP, ee] * tr[e]
            inside = in_window(ij[q, J_ONSET, ee], ij[q, J_END, ee], tw[e])
            sc[3, e] += w if inside else 0.0


@nb.njit(**JIT)  # called, not inlined: compiled once, not at every call site
def _deriv(p, g, xs, tc, tw, s0, n, u, kk, sc, tr, exact):
    """``kk[k, :n]`` = ẋ_k of the block's slots (eq. 2.1 with the actuator path of eq.
    2.3-2.4); ``sc`` ``(5, n)`` scratch receives (ρ, ζ, d, Ω) and the plant terms, ``tr``
    ``(n,)`` the sin/cos; ``exact``: libm-checked sin/cos (a block outside the fast range),
    else fast."""
    m = xs.shape[0]
    for k in range(m):
        for e in range(n):
            sc[4, e] = 0.0
        _plant_terms(p, g, k, xs, tc, s0, n, sc, tr, exact)
        if k < m - 1:
            for e in range(n):
                kk[k, e] = xs[k + 1, e] + sc[4, e]
        else:
            for e in range(n):
                kk[k, e] = sc[4, e]
    _actuator(p, g, xs, tc, tw, s0, n, sc, tr, exact)
    for e in range(n):
        kk[m - 1, e] += applied(sc[0, e], sc[1, e], sc[2, e], sc[3, e], u[e])


# ------------------------------------------------------------------------------ one block
@nb.njit(**JIT)
def _blocks(x, u, t0, h, n_sub, method, slots, active, out_x, out_sig, b0, b1, time_exact):
    """Blocks ``b0 … b1-1`` of the slot table's ``blocks`` (up to :data:`BLOCK` slots each):
    each block's states gathered once from ``(E, N, m)`` into slot-innermost scratch,
    integrated there and scattered back once. The serial entry point itself (a wrapper around
    it would re-optimise all of its code once more when compiled). ``slots`` is a
    :class:`SlotParams` as a plain tuple (:func:`mas_envs.core.jit.plain`)."""
    p = SlotParams(*slots)
    m = x.shape[2]
    nb_ = BLOCK
    xs = np.empty((m, nb_))
    tmp = np.empty((m, nb_))
    acc = np.empty((m, nb_))
    kk = np.empty((MAX_STAGES, m, nb_))
    sc = np.empty((5, nb_))
    tr = np.empty(nb_)
    ub = np.empty(nb_)
    tb = np.empty(nb_)
    tc = np.empty(nb_)
    tw = np.empty(nb_)
    live = np.empty(nb_, np.bool_)
    limit = FAST_RANGE / p.x_scale
    for blk in range(b0, b1):
        # unsigned slot offsets: a signed index gets numba's negative-index wrap-around, which
        # keeps the slot loops below from vectorising (measured 14x slower per element)
        g = p.blocks[blk, 0]
        s0 = nb.uint64(p.blocks[blk, 1])
        n = nb.uint64(p.blocks[blk, 2])
        _one_block(x, u, t0, h, n_sub, method, p, active, out_x, out_sig, g, s0, n, time_exact, xs,
                   tmp, acc, kk, sc, tr, ub, tb, tc, tw, live, limit)  # fmt: skip


@nb.njit(inline="always", **JIT)
def _one_block(x, u, t0, h, n_sub, method, p, active, out_x, out_sig, g, s0, n, time_exact, xs, tmp,
               acc, kk, sc, tr, ub, tb, tc, tw, live, limit):  # fmt: skip
    """Slots ``s0 … s0+n-1`` (group ``g``) of :func:`_blocks` (scratch arrays given)."""
    m = x.shape[2]
    for e in range(n):
        ee, i = p.slot_env[s0 + e], p.slot_agent[s0 + e]
        for k in range(m):
            xs[k, e] = x[ee, i, k]
        ub[e] = u[ee, i]
        tb[e] = t0[ee]
        live[e] = active[ee]
    for s in range(n_sub):
        for e in range(n):
            tw[e] = (tb[e] + s * h) + 0.5 * h
        big = 0.0
        for k in range(m):
            for e in range(n):
                if live[e]:  # a frozen diverged env does not switch its block
                    big = max(big, abs(xs[k, e]))
        exact = time_exact or not (big <= limit)  # NaN: exact too
        for stage in range(STAGES[method]):
            for e in range(n):
                tc[e] = (tb[e] + s * h) + h * C[method, stage]
            if stage == 0:
                arg = xs
            else:
                arg = tmp
                for k in range(m):
                    for e in range(n):
                        tmp[k, e] = xs[k, e]
                for j in range(stage):
                    a = A[method, stage, j]
                    if a != 0.0:
                        ha = h * a
                        for k in range(m):
                            for e in range(n):
                                tmp[k, e] += ha * kk[j, k, e]
            _deriv(p, g, arg, tc, tw, s0, n, ub, kk[stage], sc, tr, exact)
            if s == 0 and stage == 0:
                _signals(p, out_sig, s0, n, sc, ub)
        for k in range(m):
            for e in range(n):
                acc[k, e] = 0.0
        for stage in range(STAGES[method]):
            w = W[method, stage]
            if w != 0.0:
                for k in range(m):
                    for e in range(n):
                        acc[k, e] += w * kk[stage, k, e]
        hd = h / DEN[method]
        for k in range(m):
            for e in range(n):
                xs[k, e] += hd * acc[k, e]
    for e in range(n):
        ee, i = p.slot_env[s0 + e], p.slot_agent[s0 + e]
        for k in range(m):
            out_x[ee, i, k] = xs[k, e] if live[e] else x[ee, i, k]


@nb.njit(inline="always", **JIT)
def _signals(p, out_sig, s0, n, sc, ub):
    """(ρ, ζ, d, Ω, u_applied) at the start of the step (first stage of the first substep)."""
    for e in range(n):
        ee, i = p.slot_env[s0 + e], p.slot_agent[s0 + e]
        out_sig[ee, i, SIG_RHO] = sc[0, e]
        out_sig[ee, i, SIG_ZETA] = sc[1, e]
        out_sig[ee, i, SIG_D] = sc[2, e]
        out_sig[ee, i, SIG_OMEGA] = sc[3, e]
        out_sig[ee, i, SIG_U_APPLIED] = applied(sc[0, e], sc[1, e], sc[2, e], sc[3, e], ub[e])


# ------------------------------------------------------------------------------ entry points
@nb.njit(parallel=True, **JIT)
def _parallel(x, u, t0, h, n_sub, method, slots, active, out_x, out_sig, b0, b1, time_exact):
    for b in nb.prange(b0, b1):
        _blocks(x, u, t0, h, n_sub, method, slots, active, out_x, out_sig, b, b + 1, time_exact)


def control_step(x, u, t0, h, n_sub, method, params: KernelParams, active):
    """Advance ``x`` ``(E, N, m)`` by ``n_sub`` substeps of length ``h`` under commanded ``u``
    ``(E, N)`` from times ``t0`` ``(E,)``; envs with ``active[e] == False`` are copied.
    Returns ``(x_new (E, N, m), signals (E, N, 5))``, the signals being (ρ, ζ, d, Ω,
    u_applied) at the start of the step."""
    out_x = np.empty_like(x)
    out_sig = np.empty((x.shape[0], x.shape[1], 5))
    fn = dispatch(_blocks, _parallel, x.shape[0])
    slots = params.slots
    fn(x, u, t0, h, n_sub, method, plain(slots), active, out_x, out_sig, 0, len(slots.blocks),
       params.time_exact)  # fmt: skip
    return out_x, out_sig


def warm_up() -> None:
    """Compile the kernel (cached on disk after the first run): the serial build, the one of
    batches below :data:`~mas_envs.core.jit.PARALLEL_MIN_ENVS` envs."""
    e, n, m = 1, 1, 2
    z = np.zeros
    p = make_params(z((n, m, 1), np.int64), z((n, m, 1, 3)), z((n, m, 1, 3)), z((e, n, 1, 9)),
                    z((e, n, 1, 6)), z((e, n, 1, 4)), z((e, n, 1, 6)))  # fmt: skip
    control_step(z((e, n, m)), z((e, n)), z(e), 0.001, 1, 1, p, np.ones(e, bool))
