"""Compiled per-step laws of the analytic controllers (numba), one formula per quantity.

:func:`adaptive_fuzzy_step_serial` / ``_parallel`` advance the finite-time adaptive fuzzy
backstepping controller (MODEL.md §6.3, :mod:`controllers.adaptive_fuzzy`) and
:func:`smc_paper_step_serial` / ``_parallel`` the paper's literal sliding-mode law (§6.2,
:mod:`controllers.smc_paper`) by one control step for every (env, follower), updating the
adaptive state arrays in place. The serial and the ``parallel=True`` builds are separate
Python functions (numba's on-disk cache keys on the function, so compiling one function
with two flag sets would make the two builds overwrite each other's cache entries).

The normalised fuzzy basis is evaluated exactly as :class:`controllers.fuzzy.FuzzyBasis`
does (log-memberships, maximum subtracted, clipped input, per-input normalisation, grid
rules in C order as left-to-right products), and ``Ĥᵀφ`` is summed in numpy's pairwise
order, so the results agree with the numpy formulation to the last bit except where numpy's
SIMD ``exp`` / ``pow`` differ from the C library's by one ulp.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")

#: batches with at least this many envs use the parallel builds
PARALLEL_MIN_ENVS = 16

# indices into the float parameter vector of the adaptive-fuzzy kernel (see ``af_params``)
AF_C, AF_CF, AF_P, AF_TAU, AF_AGAIN, AF_GH, AF_GRHO, AF_GZETA = range(8)
AF_SH, AF_SRHO, AF_SZETA, AF_GKAPPA, AF_RMIN, AF_RMAX, AF_DT, AF_UMAX, AF_KBOUND = range(8, 17)
# flag bits of the adaptive-fuzzy kernel
AF_GRAPH, AF_COMPENSATE, AF_EST_RHO, AF_NUSSBAUM, AF_KAPPA_NORM = 1, 2, 4, 8, 16

# indices into the float parameter vector of the smc-paper kernel
SMC_LAM, SMC_K, SMC_GRHO, SMC_GZETA, SMC_GH, SMC_RMIN, SMC_RMAX, SMC_DT, SMC_UMAX = range(9)


# ----------------------------------------------------------------------------- fuzzy basis
@nb.njit(**_JIT)
def _memberships(v, centres, sigma, lo, hi, out):
    """Normalised 1-D memberships ``mu_l(v) / sum_l mu_l(v)`` into ``out`` (L,), computed
    in log space with the maximum subtracted, like ``fuzzy._normalised_memberships``."""
    n = centres.shape[0]
    vc = min(max(v, lo), hi)
    top = -np.inf
    for l in range(n):
        zl = (vc - centres[l]) / sigma
        lw = zl * zl * -0.5
        out[l] = lw
        if lw > top:
            top = lw
    s = 0.0
    for l in range(n):
        w = math.exp(out[l] - top)
        out[l] = w
        s += w
    for l in range(n):
        out[l] /= s


@nb.njit(**_JIT)
def _outer(prev, n_prev, w, out):
    """Grid rules of one more input: ``out[j L + l] = prev[j] * w[l]`` (C order)."""
    n = w.shape[0]
    for j in range(n_prev):
        pj = prev[j]
        for l in range(n):
            out[j * n + l] = pj * w[l]


@nb.njit(**_JIT)
def _dot(h, phi, lo, n):
    """``sum_j h[lo + j] phi[lo + j]`` over ``n`` terms in numpy's pairwise summation order
    (8 running sums for up to 128 terms, halving above), i.e. ``(h * phi).sum(-1)``."""
    if n < 8:
        res = 0.0
        for j in range(n):
            res += h[lo + j] * phi[lo + j]
        return res
    if n <= 128:
        r0 = h[lo] * phi[lo]
        r1 = h[lo + 1] * phi[lo + 1]
        r2 = h[lo + 2] * phi[lo + 2]
        r3 = h[lo + 3] * phi[lo + 3]
        r4 = h[lo + 4] * phi[lo + 4]
        r5 = h[lo + 5] * phi[lo + 5]
        r6 = h[lo + 6] * phi[lo + 6]
        r7 = h[lo + 7] * phi[lo + 7]
        j = 8
        stop = n - n % 8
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
            j += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while j < n:
            res += h[lo + j] * phi[lo + j]
            j += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _dot(h, phi, lo, n2) + _dot(h, phi, lo + n2, n - n2)


@nb.njit(**_JIT)
def _grid_phis(x, m, centres, sigma, lo, hi, w, phi, offsets):
    """Grid bases over ``x[:1], x[:2], …, x[:m]`` into ``phi`` (basis k at ``offsets[k]``);
    ``w`` (L,) is scratch. Basis k is basis k-1 times the memberships of input k."""
    n = centres.shape[0]
    _memberships(x[0], centres, sigma, lo, hi, w)
    for l in range(n):
        phi[l] = w[l]
    for k in range(1, m):
        _memberships(x[k], centres, sigma, lo, hi, w)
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
            _memberships(mean, centres, sigma, lo, hi, out[r])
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
        _grid_phis(x[r], n, centres, sigma, lo, hi, w, phi, offsets)
        out[r, :] = phi[offsets[n - 1] :]
    return out


# ----------------------------------------------------------------------------- adaptive fuzzy
@nb.njit(**_JIT)
def _sig(z, p):
    """``sig(z)^p = sign(z)·|z|^p``."""
    return np.sign(z) * abs(z) ** p


@nb.njit(**_JIT)
def _af_env(
    e, obs, ox, oref, oerr, fresh, coup, dgain, nuss, centres, sigma, lo, hi, offsets,
    prm, flags, H, rho_hat, zeta_hat, kappa, r, z, f_hat, u_last, act,
):  # fmt: skip
    """One control step of env ``e`` (all its followers); see :func:`adaptive_fuzzy_step_serial`."""
    n_agents, m = z.shape[1], z.shape[2]
    c, c_f, p, tau, again = prm[AF_C], prm[AF_CF], prm[AF_P], prm[AF_TAU], prm[AF_AGAIN]
    dt, u_max = prm[AF_DT], prm[AF_UMAX]
    graph = (flags & AF_GRAPH) != 0
    compensate = (flags & AF_COMPENSATE) != 0
    est_rho = (flags & AF_EST_RHO) != 0
    x = np.empty(m)
    zz = np.empty(m)
    w = np.empty(centres.shape[0])
    phi = np.empty(offsets[m])
    for i in range(n_agents):
        for k in range(m):
            x[k] = obs[e, i, ox + k]
        _grid_phis(x, m, centres, sigma, lo, hi, w, phi, offsets)
        h = H[e, i]
        for k in range(m):
            f_hat[e, i, k] = _dot(h, phi, offsets[k], offsets[k + 1] - offsets[k])
        # step 1: z_1 = e (global) or ε (graph), α_1 (eq. 3.4 in graph mode)
        z0 = obs[e, i, oerr]
        zz[0] = z0
        robust = -c * z0 - c_f * _sig(z0, p)
        if graph:
            d = dgain[e, i]
            alpha = (robust + coup[e, i]) / d - f_hat[e, i, 0]
        else:
            d = 1.0
            alpha = robust + obs[e, i, oref + 1] - f_hat[e, i, 0]
        # steps 2..m: filter α_{k-1} (r(0) = α(0)), z_k, then α_k (k < m) or v (k = m)
        for k in range(1, m):
            r_prev = alpha if fresh[e] else r[e, i, k - 1]
            r_dot = (alpha - r_prev) / tau
            r[e, i, k - 1] = r_prev + again * (alpha - r_prev)
            zk = x[k] - r_prev
            zz[k] = zk
            coupling = (d if k == 1 else 1.0) * zz[k - 1]
            alpha = -c * zk - c_f * _sig(zk, p) - coupling - f_hat[e, i, k] + r_dot
        zm = zz[m - 1]
        v = alpha - zeta_hat[e, i] if compensate else alpha
        rho = rho_hat[e, i] if est_rho else 1.0
        if (flags & AF_NUSSBAUM) != 0:
            # N(κ) absorbs the whole unknown coefficient d·ρ, so ρ̂ stays 1 (eq. 3.35)
            u = nuss[e, i] * v / rho
            drive = zm * v
            if (flags & AF_KAPPA_NORM) != 0:  # bounded adaptation rate |κ̇| < γ_κ
                drive = drive / (1.0 + abs(drive))
            kap = kappa[e, i] + dt * prm[AF_GKAPPA] * drive
            kb = prm[AF_KBOUND]
            if kap < -kb:
                kap = -kb
            elif kap > kb:
                kap = kb
            kappa[e, i] = kap
        else:
            u = v / rho
        if u < -u_max:
            u = -u_max
        elif u > u_max:
            u = u_max
        # adaptive laws, Euler step of length Δ (σ-modification)
        g_h, s_h = prm[AF_GH], prm[AF_SH]
        for k in range(m):
            wk = g_h * ((d * zz[0]) if k == 0 else zz[k])
            for j in range(offsets[k], offsets[k + 1]):
                h[j] = h[j] + dt * (wk * phi[j] - s_h * h[j])
        if est_rho:
            rh = rho_hat[e, i]
            rh = rh + dt * (prm[AF_GRHO] * zm * u - prm[AF_SRHO] * (rh - 1.0))
            rho_hat[e, i] = min(max(rh, prm[AF_RMIN]), prm[AF_RMAX]) if rh == rh else rh
        if compensate:
            zh = zeta_hat[e, i]
            zeta_hat[e, i] = zh + dt * (prm[AF_GZETA] * zm - prm[AF_SZETA] * zh)
        for k in range(m):
            z[e, i, k] = zz[k]
        u_last[e, i] = u
        a = u / u_max
        act[e, i] = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@nb.njit(**_JIT)
def adaptive_fuzzy_step_serial(
    obs, ox, oref, oerr, fresh, coup, dgain, nuss, centres, sigma, lo, hi, offsets,
    prm, flags, H, rho_hat, zeta_hat, kappa, r, z, f_hat, u_last, act,
):  # fmt: skip
    """One step of the adaptive fuzzy law for every (env, follower), state updated in place.

    ``obs`` ``(E, N, D)`` float64 with ``x_measured`` at ``ox``, ``ref`` at ``oref`` and
    ``error_measured`` at ``oerr``; ``fresh`` ``(E,)`` envs on their first step; graph mode:
    ``coup`` = Σ_j a_ij x̄_j2 + b_i ẏ_r and ``dgain`` = d_i ``(E, N)``; ``nuss`` = N(κ)
    ``(E, N)`` at the current κ (Nussbaum gain only); ``centres``/``sigma``/``lo``/``hi``:
    the bases' sets, width and clip range; ``offsets`` ``(m+1,)``: where basis k's rules
    start in ``H`` ``(E, N, Σ rules)``; ``prm``/``flags``: gains (``AF_*``). Writes ``z``,
    ``f_hat`` ``(E, N, m)``, the saturated command ``u_last`` and ``act = u_last / u_max``.
    """
    for e in range(obs.shape[0]):
        _af_env(
            e, obs, ox, oref, oerr, fresh, coup, dgain, nuss, centres, sigma, lo, hi, offsets,
            prm, flags, H, rho_hat, zeta_hat, kappa, r, z, f_hat, u_last, act,
        )  # fmt: skip


@nb.njit(parallel=True, **_JIT)
def adaptive_fuzzy_step_parallel(
    obs, ox, oref, oerr, fresh, coup, dgain, nuss, centres, sigma, lo, hi, offsets,
    prm, flags, H, rho_hat, zeta_hat, kappa, r, z, f_hat, u_last, act,
):  # fmt: skip
    """:func:`adaptive_fuzzy_step_serial` with the envs spread over threads."""
    for e in nb.prange(obs.shape[0]):
        _af_env(
            e, obs, ox, oref, oerr, fresh, coup, dgain, nuss, centres, sigma, lo, hi, offsets,
            prm, flags, H, rho_hat, zeta_hat, kappa, r, z, f_hat, u_last, act,
        )  # fmt: skip


# ----------------------------------------------------------------------------- smc-paper
@nb.njit(**_JIT)
def _smc_env(e, obs, ox, oref, centres, sigma, lo, hi, prm, H1, H2, rho_hat, zeta_hat, s_out, f_hat, u_out, act):  # fmt: skip
    """One control step of env ``e``; see :func:`smc_paper_step_serial`."""
    n_agents, L = H1.shape[1], H1.shape[2]
    lam, k_s, dt, u_max = prm[SMC_LAM], prm[SMC_K], prm[SMC_DT], prm[SMC_UMAX]
    phi = np.empty(L)
    for i in range(n_agents):
        x1, x2 = obs[e, i, ox], obs[e, i, ox + 1]
        y, y_d, y_dd = obs[e, i, oref], obs[e, i, oref + 1], obs[e, i, oref + 2]
        s = x2 - y_d + lam * (x1 - y)  # (5.5)
        # the paper's diagonal rule list = the 1-D basis at mean(x̄) (controllers.fuzzy)
        _memberships(x1 / 2 + x2 / 2, centres, sigma, lo, hi, phi)
        f1 = _dot(H1[e, i], phi, 0, L)
        f2 = _dot(H2[e, i], phi, 0, L)
        u = (-f2 - lam * (f1 + x2 - y_d) + y_dd - zeta_hat[e, i] - k_s * s / (1.0 + abs(s)))
        u = u / rho_hat[e, i]  # (5.6)
        if u < -u_max:
            u = -u_max
        elif u > u_max:
            u = u_max
        rh = rho_hat[e, i] + dt * prm[SMC_GRHO] * s * u  # (5.7), projected
        rho_hat[e, i] = min(max(rh, prm[SMC_RMIN]), prm[SMC_RMAX]) if rh == rh else rh
        zeta_hat[e, i] = zeta_hat[e, i] + dt * prm[SMC_GZETA] * s
        g2 = dt * prm[SMC_GH] * s
        g1 = dt * prm[SMC_GH] * lam * s
        for j in range(L):
            H2[e, i, j] = H2[e, i, j] + g2 * phi[j]
            H1[e, i, j] = H1[e, i, j] + g1 * phi[j]
        s_out[e, i] = s
        f_hat[e, i, 0] = f1
        f_hat[e, i, 1] = f2
        u_out[e, i] = u
        a = u / u_max
        act[e, i] = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@nb.njit(**_JIT)
def smc_paper_step_serial(obs, ox, oref, centres, sigma, lo, hi, prm, H1, H2, rho_hat, zeta_hat, s_out, f_hat, u_out, act):  # fmt: skip
    """One step of eq. (5.5)–(5.7) for every (env, follower), state updated in place;
    ``prm``: gains (``SMC_*``), the diagonal basis' centres, width and clip range as for
    :func:`adaptive_fuzzy_step_serial`."""
    for e in range(obs.shape[0]):
        _smc_env(e, obs, ox, oref, centres, sigma, lo, hi, prm, H1, H2, rho_hat, zeta_hat, s_out, f_hat, u_out, act)  # fmt: skip


@nb.njit(parallel=True, **_JIT)
def smc_paper_step_parallel(obs, ox, oref, centres, sigma, lo, hi, prm, H1, H2, rho_hat, zeta_hat, s_out, f_hat, u_out, act):  # fmt: skip
    """:func:`smc_paper_step_serial` with the envs spread over threads."""
    for e in nb.prange(obs.shape[0]):
        _smc_env(e, obs, ox, oref, centres, sigma, lo, hi, prm, H1, H2, rho_hat, zeta_hat, s_out, f_hat, u_out, act)  # fmt: skip
