"""The normalised fuzzy basis φ(x) and the sum ``Ĥᵀφ`` as the compiled laws evaluate them
(numba; docs/model.md §6.1).

The basis is evaluated exactly as :class:`controllers.fuzzy.FuzzyBasis` does
(log-memberships, maximum subtracted, clipped input, per-input normalisation, grid rules in C
order as left-to-right products), and ``Ĥᵀφ`` is summed in numpy's pairwise order, so the
results agree with the numpy formulation to a few ulp: the memberships of equally spaced
centres come from two exponentials and a recurrence (:func:`memberships`), and numpy's SIMD
``exp`` / ``pow`` differ from the C library's by one ulp (:mod:`controllers._kernels`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mas_envs.core.jit import JIT as _JIT  # the project's numba settings (mas_envs.core.jit)

#: unsigned indices: a signed one gets numba's negative-index wrap-around on every access
_U = nb.uint64


@nb.njit(**_JIT)
def memberships(v, centres, sigma, lo, hi, out):
    """Normalised 1-D memberships ``mu_l(v) / sum_l mu_l(v)`` into ``out`` (L,), the Gaussians
    ``exp(-((v - c_l)/sigma)^2 / 2)`` divided by their largest value (the maximum subtracted in
    log space, like ``fuzzy._normalised_memberships``).

    With equally spaced centres (every fuzzy set this project builds) two exponentials give
    all L values: from the nearest centre l*, where the scaled value is 1, the ratio of
    neighbours is ``w_{l+1}/w_l = exp(z_l·δ - δ²/2)`` (z_l = (v - c_l)/sigma,
    δ = spacing/sigma), and each further step multiplies that ratio by ``exp(-δ²)``; going
    down, by symmetry. The ratios only shrink away from l*, so nothing overflows. The result
    differs from the L-exponential form by a few ulp (tests/test_controller_kernel.py holds it
    to 1e-12 of the numpy basis); other centres take the L exponentials.
    """
    n = centres.shape[0]
    vc = min(max(v, lo), hi)
    if n >= 3 and _uniform(centres):
        step = centres[1] - centres[0]
        q0 = 0  # the nearest centre (the largest membership)
        best = abs(vc - centres[0])
        for q in range(1, n):
            dq = abs(vc - centres[q])
            if dq < best:
                best, q0 = dq, q
        dl = step / sigma
        z0 = (vc - centres[q0]) / sigma
        shrink = math.exp(-dl * dl)
        out[q0] = 1.0
        s = 1.0
        r = math.exp(z0 * dl - 0.5 * dl * dl)  # w_{q0+1} / w_{q0}
        w = 1.0
        for q in range(q0 + 1, n):
            w *= r
            out[q] = w
            s += w
            r *= shrink
        r = math.exp(-z0 * dl - 0.5 * dl * dl)  # w_{q0-1} / w_{q0}
        w = 1.0
        for q in range(q0 - 1, -1, -1):
            w *= r
            out[q] = w
            s += w
            r *= shrink
    else:
        top = -np.inf
        for q in range(n):
            zl = (vc - centres[q]) / sigma
            lw = zl * zl * -0.5
            out[q] = lw
            if lw > top:
                top = lw
        s = 0.0
        for q in range(n):
            w = math.exp(out[q] - top)
            out[q] = w
            s += w
    inv = 1.0 / s
    for q in range(n):
        out[q] *= inv


@nb.njit(**_JIT)
def _uniform(centres):
    """Whether ``centres`` are increasing and equally spaced (to 1e-12 of the spacing)."""
    step = centres[1] - centres[0]
    if not step > 0.0:
        return False
    for q in range(2, centres.shape[0]):
        if abs((centres[q] - centres[q - 1]) - step) > 1e-12 * step:
            return False
    return True


@nb.njit(**_JIT)
def _outer(prev, n_prev, w, out):
    """Grid rules of one more input: ``out[j L + q] = prev[j] * w[q]`` (C order)."""
    n = w.shape[0]
    for j in range(n_prev):
        pj = prev[j]
        for q in range(n):
            out[j * n + q] = pj * w[q]


@nb.njit(**_JIT)
def _dot_block(h, phi, lo_, n_):
    """``sum_j h[lo + j] phi[lo + j]``, ``n <= 128`` terms, in numpy's pairwise order: a
    plain running sum below 8 terms, else 8 interleaved running sums combined as a tree
    (indices unsigned: a signed one gets numba's negative-index wrap-around per access)."""
    lo, n = _U(lo_), _U(n_)
    if n < 8:
        res = 0.0
        for j in range(n):
            res += h[lo + j] * phi[lo + j]
        return res
    r0 = h[lo] * phi[lo]
    r1 = h[lo + 1] * phi[lo + 1]
    r2 = h[lo + 2] * phi[lo + 2]
    r3 = h[lo + 3] * phi[lo + 3]
    r4 = h[lo + 4] * phi[lo + 4]
    r5 = h[lo + 5] * phi[lo + 5]
    r6 = h[lo + 6] * phi[lo + 6]
    r7 = h[lo + 7] * phi[lo + 7]
    j = _U(8)
    stop = n - n % _U(8)
    while j < stop:
        q = lo + j
        r0 += h[q] * phi[q]
        r1 += h[q + 1] * phi[q + 1]
        r2 += h[q + 2] * phi[q + 2]
        r3 += h[q + 3] * phi[q + 3]
        r4 += h[q + 4] * phi[q + 4]
        r5 += h[q + 5] * phi[q + 5]
        r6 += h[q + 6] * phi[q + 6]
        r7 += h[q + 7] * phi[q + 7]
        j += _U(8)
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while j < n:
        res += h[lo + j] * phi[lo + j]
        j += _U(1)
    return res


@nb.njit(**_JIT)
def _half(n):
    """numpy's pairwise split point: about half, a multiple of 8."""
    n2 = n // 2
    return n2 - n2 % 8


@nb.njit(**_JIT)
def dot(h, phi, lo, n):
    """``sum_j h[lo + j] phi[lo + j]`` over ``n`` terms in numpy's pairwise summation order,
    i.e. ``(h * phi).sum(-1)``: blocks of up to 128 terms (:func:`_dot_block`), above that
    ``sum(first _half(n)) + sum(rest)``. The split tree is walked with an explicit stack
    (numba's on-disk cache does not support recursive functions reliably)."""
    if n <= 128:
        return _dot_block(h, phi, lo, n)
    s_lo = np.empty(64, np.int64)
    s_n = np.empty(64, np.int64)
    s_stage = np.empty(64, np.int64)  # 1: left half pending, 2: right half pending
    s_val = np.empty(64)  # the left half's sum, once known
    s_lo[0], s_n[0] = lo, n
    sp = 1
    while True:
        t = sp - 1
        if s_n[t] > 128:  # descend into its left half
            s_stage[t] = 1
            s_lo[sp], s_n[sp] = s_lo[t], _half(s_n[t])
            sp += 1
            continue
        val = _dot_block(h, phi, s_lo[t], s_n[t])
        sp -= 1
        while sp > 0:  # hand the finished sum to its parent
            p = sp - 1
            if s_stage[p] == 1:  # left half done: keep it, start the right half
                s_val[p] = val
                s_stage[p] = 2
                n2 = _half(s_n[p])
                s_lo[sp], s_n[sp] = s_lo[p] + n2, s_n[p] - n2
                sp += 1
                break
            val = s_val[p] + val  # both halves done
            sp -= 1
        if sp == 0:
            return val


@nb.njit(**_JIT)
def grid_phis(x, m, centres, sigma, lo, hi, w, phi, offsets):
    """Grid bases over ``x[:1], x[:2], …, x[:m]`` into ``phi`` (basis k at ``offsets[k]``);
    ``w`` (L,) is scratch. Basis k is basis k-1 times the memberships of input k."""
    n = centres.shape[0]
    memberships(x[0], centres, sigma, lo, hi, w)
    for q in range(n):
        phi[q] = w[q]
    for k in range(1, m):
        memberships(x[k], centres, sigma, lo, hi, w)
        o_prev, o = offsets[k - 1], offsets[k]
        _outer(phi[o_prev:o], o - o_prev, w, phi[o:])


@nb.njit(**_JIT)
def fuzzy_basis(x, centres, sigma, lo, hi, diagonal):
    """Normalised basis of the rows of ``x`` ``(B, n)`` -> ``(B, rules)``: the ``grid``
    (``L**n`` rules) or, with ``diagonal``, the 1-D basis at ``mean(x)`` (``L`` rules; pass
    ``FuzzyBasis``'s own width and clip range). For tests against :class:`FuzzyBasis`."""
    b, n = x.shape
    L = centres.shape[0]
    w = np.empty(L)
    if diagonal:
        out = np.empty((b, L))
        for r in range(b):
            mean = 0.0
            for k in range(n):
                mean += x[r, k] / n
            memberships(mean, centres, sigma, lo, hi, out[r])
        return out
    offsets = np.empty(n + 1, np.int64)
    offsets[0] = 0
    size = L
    for k in range(n):
        offsets[k + 1] = offsets[k] + size
        size *= L
    phi = np.empty(offsets[n])
    out = np.empty((b, offsets[n] - offsets[n - 1]))
    for r in range(b):
        grid_phis(x[r], n, centres, sigma, lo, hi, w, phi, offsets)
        out[r, :] = phi[offsets[n - 1] :]
    return out


# ------------------------------------------------------------------ lanes: envs innermost
# The same basis and sums for a block of ``nl`` envs at once, env axis last ("lanes"), so
# that the loops over envs vectorise: each lane gets the bits the one-env functions above
# give it (tests/test_controller_kernel.py). Indices are unsigned (a signed one gets numba's
# negative-index wrap-around, which keeps a loop from vectorising), masks are selects into
# fresh rows (a select that may store the old value back becomes a masked store, which is
# slow on these CPUs), every load comes before a select (a load in one branch becomes a
# masked load), and comparisons are of doubles (AVX2 has no unsigned 64-bit compare).


@nb.njit(inline="always", **_JIT)
def memberships_lanes(xk, nl, centres, sigma, lo, hi, uniform, out, sc, sc2):
    """:func:`memberships` of ``xk[ln]`` into ``out[:, ln]`` for lanes ``ln < nl``. ``uniform``:
    the centres are equally spaced (:func:`_uniform`, checked once by the caller); ``sc``
    ``(6, lanes)`` and ``sc2`` ``(5, L, lanes)`` are scratch.

    The nearest centre is found as :func:`memberships` finds it (the first of the smallest
    distances, over every set). Its recurrence then runs as two sweeps over every set for
    every lane (up from the nearest centre, then down), each step a select, adding the terms
    to the sum in the same order. Each step of a sweep is four loops of one store each: a
    loop that wrote three arrays and read four was more than LLVM's overlap checks allow
    before vectorising, and stayed scalar (0.94x the kernel's time split, interleaved).
    """
    n = _U(centres.shape[0])
    if not (n >= 3 and uniform):
        for ln in range(nl):
            memberships(xk[ln], centres, sigma, lo, hi, sc[0])
            for q in range(n):
                out[q, ln] = sc[0, q]
        return
    vc, z0, r, qi, inv, wq = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5]
    up, rup, dn, rdn, s_dn = sc2[0], sc2[1], sc2[2], sc2[3], sc2[4]
    s_up = out  # the running sum of the up sweep, row q (overwritten by the values below)
    c0 = centres[0]
    step = centres[1] - centres[0]
    top = n - _U(1)
    best, cq = r, inv  # free until the exponentials: the smallest distance, its centre
    for ln in range(nl):
        v = min(max(xk[ln], lo), hi)
        vc[ln], best[ln], cq[ln], qi[ln] = v, abs(v - c0), c0, 0.0
    for q in range(_U(1), n):  # memberships' search: the first of the smallest distances
        cq_, fq = centres[q], float(q)
        for ln in range(nl):
            b, c_, i_ = best[ln], cq[ln], qi[ln]  # loads before the selects
            dq = abs(vc[ln] - cq_)
            best[ln] = dq if dq < b else b
            cq[ln] = cq_ if dq < b else c_
            qi[ln] = fq if dq < b else i_
    for ln in range(nl):
        z0[ln] = (vc[ln] - cq[ln]) / sigma
    dl = step / sigma
    shrink = math.exp(-dl * dl)
    for ln in range(nl):  # libm: a loop of its own
        r[ln] = math.exp(z0[ln] * dl - 0.5 * dl * dl)  # w_{q0+1} / w_{q0}
    for ln in range(nl):
        up[0, ln] = 1.0 if qi[ln] == 0.0 else 0.0
        rup[0, ln] = r[ln]
        s_up[0, ln] = 1.0
    # each sweep step: four loops of one store and at most three loads (see the docstring)
    for q in range(_U(1), n):
        fq = float(q)
        for ln in range(nl):
            wq[ln] = up[q - _U(1), ln] * rup[q - _U(1), ln]
        for ln in range(nl):
            w, at = wq[ln], 1.0 if fq == qi[ln] else 0.0
            up[q, ln] = w if fq > qi[ln] else at
        for ln in range(nl):  # s + 0.0 = s (s >= 1)
            w, add = wq[ln], s_up[q - _U(1), ln]
            s_up[q, ln] = add + (w if fq > qi[ln] else 0.0)
        for ln in range(nl):
            held, r0 = rup[q - _U(1), ln] * shrink, r[ln]
            rup[q, ln] = held if fq > qi[ln] else r0
    for ln in range(nl):
        r[ln] = math.exp(-z0[ln] * dl - 0.5 * dl * dl)  # w_{q0-1} / w_{q0}
    for ln in range(nl):
        dn[top, ln] = 1.0 if qi[ln] == float(top) else 0.0
        rdn[top, ln] = r[ln]
        s_dn[top, ln] = s_up[top, ln]
    for qq in range(_U(1), n):
        q = top - qq
        fq = float(q)
        for ln in range(nl):
            wq[ln] = dn[q + _U(1), ln] * rdn[q + _U(1), ln]
        for ln in range(nl):
            w, at = wq[ln], 1.0 if fq == qi[ln] else 0.0
            dn[q, ln] = w if fq < qi[ln] else at
        for ln in range(nl):
            w, add = wq[ln], s_dn[q + _U(1), ln]
            s_dn[q, ln] = add + (w if fq < qi[ln] else 0.0)
        for ln in range(nl):
            held, r0 = rdn[q + _U(1), ln] * shrink, r[ln]
            rdn[q, ln] = held if fq < qi[ln] else r0
    for ln in range(nl):
        inv[ln] = 1.0 / s_dn[0, ln]
    for q in range(n):
        fq = float(q)
        for ln in range(nl):
            d, u = dn[q, ln], up[q, ln]
            out[q, ln] = (d if fq < qi[ln] else u) * inv[ln]


# not inlined: one compiled copy for dot_lanes' two call sites, 1.7 s less to compile (of 12)
# and the same speed
@nb.njit(_nrt=False, **_JIT)
def _dot_block_lanes(h, i, e0, nl, lo_, n_, phi, acc, out):
    """:func:`_dot_block` for every lane: ``out[ln] = sum_j h[i, lo + j, e0 + ln] phi[lo + j, ln]``
    (``n <= 128``), ``acc`` ``(8, lanes)`` the eight running sums."""
    lo, n = _U(lo_), _U(n_)
    if n < 8:
        for ln in range(nl):
            out[ln] = 0.0
        for j in range(n):
            for ln in range(nl):
                out[ln] += h[i, lo + j, e0 + ln] * phi[lo + j, ln]
        return
    for t in range(_U(8)):
        for ln in range(nl):
            acc[t, ln] = h[i, lo + t, e0 + ln] * phi[lo + t, ln]
    j = _U(8)
    stop = n - n % _U(8)
    while j < stop:
        for t in range(_U(8)):
            q = lo + j + t
            for ln in range(nl):
                acc[t, ln] += h[i, q, e0 + ln] * phi[q, ln]
        j += _U(8)
    for ln in range(nl):
        out[ln] = ((acc[0, ln] + acc[1, ln]) + (acc[2, ln] + acc[3, ln])) + (
            (acc[4, ln] + acc[5, ln]) + (acc[6, ln] + acc[7, ln])
        )
    while j < n:
        for ln in range(nl):
            out[ln] += h[i, lo + j, e0 + ln] * phi[lo + j, ln]
        j += _U(1)


@nb.njit(inline="always", **_JIT)
def dot_lanes(h, i, e0, nl, lo, n, phi, acc, stack, held, out):
    """:func:`dot` for every lane: ``out[ln] = sum_j h[i, lo + j, e0 + ln] phi[lo + j, ln]`` over
    ``n`` terms in numpy's pairwise order (``h`` ``(N, W, E)`` the state, ``phi`` ``(R,
    lanes)``); ``stack`` ``(64, 3)`` int64 and ``held`` ``(64, lanes)`` hold the split tree's
    pending halves, as :func:`dot`'s explicit stack does."""
    if n <= 128:
        _dot_block_lanes(h, i, e0, nl, lo, n, phi, acc, out)
        return
    stack[0, 0], stack[0, 1] = lo, n
    sp = 1
    while True:
        t = sp - 1
        if stack[t, 1] > 128:  # descend into its left half
            stack[t, 2] = 1
            stack[sp, 0], stack[sp, 1] = stack[t, 0], _half(stack[t, 1])
            sp += 1
            continue
        _dot_block_lanes(h, i, e0, nl, stack[t, 0], stack[t, 1], phi, acc, out)
        sp -= 1
        while sp > 0:  # hand the finished sums to their parent
            p = sp - 1
            if stack[p, 2] == 1:  # left half done: keep it, start the right half
                for ln in range(nl):
                    held[p, ln] = out[ln]
                stack[p, 2] = 2
                n2 = _half(stack[p, 1])
                stack[sp, 0], stack[sp, 1] = stack[p, 0] + n2, stack[p, 1] - n2
                sp += 1
                break
            for ln in range(nl):
                out[ln] = held[p, ln] + out[ln]
            sp -= 1
        if sp == 0:
            return


@nb.njit(inline="always", **_JIT)
def grid_phis_lanes(wv, nl, m, L, offsets, phi):
    """:func:`grid_phis` from the lanes' memberships ``wv`` ``(m, L, lanes)`` into ``phi``
    ``(R, lanes)``: basis k is basis k-1 times the memberships of input k (C order)."""
    for q in range(_U(L)):
        for ln in range(nl):
            phi[q, ln] = wv[0, q, ln]
    for k in range(_U(1), _U(m)):
        o_prev, o = _U(offsets[k - 1]), _U(offsets[k])
        for j in range(o - o_prev):
            for q in range(_U(L)):
                row = o + j * _U(L) + q
                for ln in range(nl):
                    phi[row, ln] = phi[o_prev + j, ln] * wv[k, q, ln]
