"""Compiled per-step laws of the analytic controllers (numba), one formula per quantity.

The finite-time adaptive fuzzy backstepping controller (docs/model.md §6.3,
:mod:`controllers.adaptive_fuzzy`) has two kernels that advance every (env, follower) by one
control step, updating the adaptive state in place: :func:`adaptive_fuzzy_step_serial` one
env at a time, and :func:`adaptive_fuzzy_lanes_serial` / ``_parallel`` with the envs as the
vector lane (the basis, the sums Ĥᵀφ and the Ĥ laws run over a block of envs in the innermost
loop, so LLVM vectorises them). Both keep the state in the lane layout ``(follower, column,
env)`` and share one formula for everything outside the basis (:func:`_af_backstep`).
The paper's literal sliding-mode law (§6.2) has its kernel in :mod:`controllers._smc_kernel`,
which uses this module's shared pieces. The serial and the ``parallel=True`` builds are
separate Python functions (numba's on-disk cache keys on the function, so compiling one
function with two flag sets would make the two builds overwrite each other's cache entries).

The normalised fuzzy basis (:mod:`controllers._basis_kernel`) is evaluated exactly as
:class:`controllers.fuzzy.FuzzyBasis` does (log-memberships, maximum subtracted, clipped
input, per-input normalisation, grid rules in C order as left-to-right products), and
``Ĥᵀφ`` is summed in numpy's pairwise order, so the results agree with the numpy formulation
to the last bit except where numpy's SIMD ``exp`` / ``pow`` differ from the C library's by
one ulp (a few percent of calls; the estimates then differ by ~1e-16 relative, and the
float32 actions and observations of a rollout are in practice unchanged). Every (env,
follower) is computed alone, in the same order of operations in both kernels, so a batch of
E envs gives bit for bit the results of E single-env runs, per-env or lane, serial or
parallel.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from controllers._basis_kernel import (
    _U,
    _uniform,
    dot,
    dot_lanes,
    grid_phis,
    grid_phis_lanes,
    memberships_lanes,
)
from mas_envs.core.jit import JIT as _JIT  # the project's numba settings (mas_envs.core.jit)

# The parallel builds run for batches of at least mas_envs.core.jit.PARALLEL_MIN_ENVS envs.
# The law costs ~1-1.5 µs per follower, so smaller batches cannot amortise a parallel launch
# (under load with numba's OpenMP layer one launch can wait ~9 ms).

# Adaptive fuzzy: float parameters ``prm`` (AF_*), int parameters ``iprm`` = (offset of
# x_measured, of ref, of error_measured in the observation, flag bits, m, then the m + 1
# rule offsets of the bases in the state row), and the per-follower state row (af_columns).
AF_C, AF_CF, AF_P, AF_TAU, AF_ALPHA_GAIN, AF_GH, AF_GRHO, AF_GZETA = range(8)
AF_SH, AF_SRHO, AF_SZETA, AF_GKAPPA, AF_RMIN, AF_RMAX, AF_DT, AF_UMAX, AF_KBOUND = range(8, 17)
AF_SIGMA, AF_LO, AF_HI = range(17, 20)  # basis width and input clip range
AF_N_PRM = 20
AF_GRAPH, AF_COMPENSATE, AF_EST_RHO, AF_NUSSBAUM, AF_KAPPA_NORM = 1, 2, 4, 8, 16
# ``aux`` (E, N, 3) inputs computed in numpy: N(κ), Σ_j a_ij x̄_j2 + b_i ẏ_r, d_i
AUX_NUSS, AUX_COUP, AUX_D = 0, 1, 2


def params(n_prm: int, values: dict[int, float]) -> np.ndarray:
    """The float parameter array of a law, filled by index name (``{AF_C: g.c, ...}``); every
    slot must be given once."""
    out = np.full(n_prm, np.nan)
    for idx, value in values.items():
        out[idx] = value
    missing = [k for k in range(n_prm) if k not in values]
    if missing or len(values) != n_prm:
        raise ValueError(f"parameter slots {missing} not filled ({len(values)} of {n_prm} given)")
    return out


def _columns(names) -> dict[str, int | slice]:
    out, start = {}, 0
    for name, size in names:
        out[name] = start if size is None else slice(start, start + size)
        start += 1 if size is None else size
    return out


def af_columns(m: int, n_rules: int) -> dict[str, int | slice]:
    """Columns of the adaptive-fuzzy state row (``n_rules``: all bases' rules together): an
    int for a per-follower scalar, a slice for a vector."""
    names = [("H", n_rules), ("rho_hat", None), ("zeta_hat", None), ("kappa", None),
             ("r", max(m - 1, 1)), ("z", m), ("f_hat", m), ("u_last", None), ("act", None)]  # fmt: skip
    return _columns(names)


def kernel_obs(obs: np.ndarray) -> np.ndarray:
    """``obs`` as the compiled laws take it: C-contiguous float32 (the env's own dtype) or
    float64, without a copy when it already is one."""
    if obs.dtype != np.float32 and obs.dtype != np.float64:
        return np.ascontiguousarray(obs, dtype=np.float64)
    return obs if obs.flags.c_contiguous else np.ascontiguousarray(obs)


def check_finite(ok: bool, name: str) -> None:
    """Raise as the numpy fuzzy basis does when a kernel refused non-finite inputs."""
    if not ok:
        raise ValueError(
            f"{name}: x_measured must be finite (it is the fuzzy basis input, docs/model.md §6.1); "
            "it contains NaN or +-inf"
        )


def state_property(name: str) -> property:
    """A controller attribute that is a view of its state rows (``policy._view(name)``);
    assigning to it writes into the rows."""

    def get(self):
        return self._view(name)

    def set_(self, value):
        self._view(name)[...] = value

    return property(get, set_, doc=f"``{name}``: a view of the state rows (written in place)")


# ----------------------------------------------------------------------------- adaptive fuzzy
@nb.njit(**_JIT)
def _sig(z, p):
    """``sig(z)^p = sign(z)·|z|^p``."""
    return np.sign(z) * abs(z) ** p


@nb.njit(**_JIT)
def _finite(obs, start, n):
    """Whether ``obs[..., start:start + n]`` is finite everywhere (the fuzzy basis input)."""
    for e in range(obs.shape[0]):
        for i in range(obs.shape[1]):
            for k in range(n):
                if not math.isfinite(obs[e, i, start + k]):
                    return False
    return True


@nb.njit(inline="always", **_JIT)
def _af_env(e, obs, fresh, P, aux, centres, prm, iprm, x, zv, dv, vv, w, phi, h):
    """One control step of env ``e`` (all its followers); see :func:`adaptive_fuzzy_step_serial`
    (``x`` (m,), ``zv`` (m, 1), ``dv`` (1,), ``vv`` (3, 1), ``w``, ``phi``, ``h`` (R,):
    scratch)."""
    xv = x.reshape((x.shape[0], 1))  # the measured state and the bases as one lane
    phi_v = phi.reshape((phi.shape[0], 1))
    n_agents = P.shape[0]
    ox, m = iprm[0], iprm[4]
    offsets = iprm[5 : 6 + m]
    c_f = _af_cols(iprm)[4]
    for i in range(n_agents):
        # Ĥ copied into a contiguous row: dot then has the one build smc-paper's rows use (a
        # strided row compiled a second one, ~2 s of a cold start)
        for j in range(_U(offsets[m])):
            h[j] = P[i, j, e]
        for k in range(m):
            x[k] = obs[e, i, ox + k]  # widened to float64 on store
        grid_phis(x, m, centres, prm[AF_SIGMA], prm[AF_LO], prm[AF_HI], w, phi, offsets)
        for k in range(m):
            P[i, c_f + k, e] = dot(h, phi, offsets[k], offsets[k + 1] - offsets[k])
        _af_backstep(P, _U(i), _U(e), _U(1), obs, fresh, aux, xv, zv, dv, vv, prm, iprm)
        _af_h_laws(P, _U(i), _U(e), _U(1), phi_v, zv, dv, vv[0], offsets, m, prm)


@nb.njit(inline="always", **_JIT)
def _af_cols(iprm):
    """Columns of the state row (as :func:`af_columns`): ρ̂, ζ̂, κ, first r, first z, first
    f̂, u (the action follows u)."""
    m = iprm[4]
    c_rho = iprm[5 + m]
    c_r = c_rho + 3
    c_z = c_r + max(m - 1, 1)
    return c_rho, c_rho + 1, c_rho + 2, c_r, c_z + m, c_z, c_z + 2 * m


@nb.njit(inline="always", **_JIT)
def _af_backstep(P, i, e0, nl, obs, fresh, aux, xv, zz, dd, vv, prm, iprm):
    """Everything of follower ``i``'s step in envs ``e0 … e0+nl-1`` but the Ĥ laws, once the
    state ``P`` ``(N, W, E)`` holds this step's f̂_k = Ĥ_kᵀφ_k: the errors z_k and virtual
    controls α_k (eq. 3.4, 3.18), the command u (saturated; Nussbaum gain, eq. 3.35), the
    laws of ρ̂, ζ̂ and κ, and the stored z, u and action. ``xv`` ``(m, nl)`` is the measured
    state, ``zz`` ``(m, nl)`` receives z and ``dd`` ``(nl,)`` the d_i the Ĥ_1 law weighs z_1
    by (1 outside graph mode); ``vv`` ``(3, nl)`` scratch. Every quantity is one loop over
    the envs (the lane), so LLVM vectorises what it can (the ``pow`` of sig(z)^p stays a
    library call per env); each env's arithmetic is the same whatever ``nl`` (the per-env
    kernel calls this with one env)."""
    oref, oerr, flags, m = iprm[1], iprm[2], iprm[3], _U(iprm[4])
    c_rho, c_zeta, c_kappa, c_r, c_f, c_z, c_u = _af_cols(iprm)
    # unsigned indices throughout (a signed one gets numba's negative-index wrap-around, and
    # uint64 with int64 would type as float64)
    c_rho, c_zeta, c_kappa, c_r = _U(c_rho), _U(c_zeta), _U(c_kappa), _U(c_r)
    c_f, c_z, c_u, one = _U(c_f), _U(c_z), _U(c_u), _U(1)
    c, c_f_gain, p, tau, again = prm[AF_C], prm[AF_CF], prm[AF_P], prm[AF_TAU], prm[AF_ALPHA_GAIN]
    dt, u_max = prm[AF_DT], prm[AF_UMAX]
    compensate = (flags & AF_COMPENSATE) != 0
    est_rho = (flags & AF_EST_RHO) != 0
    alpha, sg, r_dot = vv[0], vv[1], vv[2]
    # step 1: z_1 = e (global) or ε (graph), α_1 (eq. 3.4 in graph mode)
    for ln in range(nl):
        zz[0, ln] = np.float64(obs[e0 + ln, i, oerr])  # float() would keep float32
        sg[ln] = _sig(zz[0, ln], p)
    for ln in range(nl):
        e = e0 + ln
        robust = -c * zz[0, ln] - c_f_gain * sg[ln]
        if (flags & AF_GRAPH) != 0:
            dd[ln] = aux[e, i, AUX_D]
            alpha[ln] = (robust + aux[e, i, AUX_COUP]) / dd[ln] - P[i, c_f, e]
        else:
            dd[ln] = 1.0
            alpha[ln] = robust + np.float64(obs[e, i, oref + 1]) - P[i, c_f, e]
    # steps 2..m: filter α_{k-1} (r(0) = α(0)), z_k, then α_k (k < m) or v (k = m)
    for k in range(one, m):
        for ln in range(nl):
            e = e0 + ln
            held = P[i, c_r + k - one, e]  # read either way: a conditional load does not vectorise
            r_prev = alpha[ln] if fresh[e] else held
            r_dot[ln] = (alpha[ln] - r_prev) / tau
            P[i, c_r + k - one, e] = r_prev + again * (alpha[ln] - r_prev)
            zz[k, ln] = xv[k, ln] - r_prev
            sg[ln] = _sig(zz[k, ln], p)
        for ln in range(nl):
            coupling = (dd[ln] if k == one else 1.0) * zz[k - one, ln]
            alpha[ln] = (-c * zz[k, ln] - c_f_gain * sg[ln] - coupling - P[i, c_f + k, e0 + ln]
                         + r_dot[ln])  # fmt: skip
    for ln in range(nl):
        e = e0 + ln
        zm = zz[m - one, ln]
        v = alpha[ln] - P[i, c_zeta, e] if compensate else alpha[ln]
        rho = P[i, c_rho, e] if est_rho else 1.0
        if (flags & AF_NUSSBAUM) != 0:
            # N(κ) absorbs the whole unknown coefficient d·ρ, so ρ̂ stays 1 (eq. 3.35)
            u = aux[e, i, AUX_NUSS] * v / rho
            drive = zm * v
            if (flags & AF_KAPPA_NORM) != 0:  # bounded adaptation rate |κ̇| < γ_κ
                drive = drive / (1.0 + abs(drive))
            kap = P[i, c_kappa, e] + dt * prm[AF_GKAPPA] * drive
            kb = prm[AF_KBOUND]
            if kap < -kb:
                kap = -kb
            elif kap > kb:
                kap = kb
            P[i, c_kappa, e] = kap
        else:
            u = v / rho
        if u < -u_max:
            u = -u_max
        elif u > u_max:
            u = u_max
        # adaptive laws of ρ̂ and ζ̂, Euler step of length Δ (σ-modification)
        if est_rho:
            rh = P[i, c_rho, e]
            rh = rh + dt * (prm[AF_GRHO] * zm * u - prm[AF_SRHO] * (rh - 1.0))
            P[i, c_rho, e] = min(max(rh, prm[AF_RMIN]), prm[AF_RMAX]) if rh == rh else rh
        if compensate:
            zh = P[i, c_zeta, e]
            P[i, c_zeta, e] = zh + dt * (prm[AF_GZETA] * zm - prm[AF_SZETA] * zh)
        for k in range(m):
            P[i, c_z + k, e] = zz[k, ln]
        P[i, c_u, e] = u
        a = u / u_max
        P[i, c_u + one, e] = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@nb.njit(inline="always", **_JIT)
def _af_h_laws(P, i, e0, nl, phi, zz, dd, wk, offsets, m, prm):
    """The adaptive laws of every Ĥ_k of follower ``i`` in envs ``e0 … e0+nl-1``, an Euler
    step of length Δ with σ-modification (eq. 3.18): Ĥ_k += Δ(γ_H w_k φ_k - σ_H Ĥ_k), with
    ``w_1 = d_i z_1`` and ``w_k = z_k``. ``phi`` ``(R, nl)`` the bases, ``zz`` ``(m, nl)`` and
    ``dd`` ``(nl,)`` from :func:`_af_backstep`, ``wk`` ``(nl,)`` scratch. Unsigned indices: a
    signed one gets numba's negative-index wrap-around on every access (this loop took a
    quarter of the law's time that way)."""
    dt, g_h, s_h = prm[AF_DT], prm[AF_GH], prm[AF_SH]
    for k in range(m):
        for ln in range(nl):
            wk[ln] = g_h * ((dd[ln] * zz[0, ln]) if k == 0 else zz[k, ln])
        for j in range(_U(offsets[k]), _U(offsets[k + 1])):
            for ln in range(nl):
                P[i, j, e0 + ln] = P[i, j, e0 + ln] + dt * (
                    wk[ln] * phi[j, ln] - s_h * P[i, j, e0 + ln]
                )


@nb.njit(**_JIT)
def adaptive_fuzzy_step_serial(obs, fresh, P, aux, centres, prm, iprm):
    """One step of the adaptive fuzzy law for every (env, follower), state updated in place,
    one env at a time (the build for batches below :data:`LANE_MIN_ENVS` envs).

    ``obs`` ``(E, N, D)`` (float32 or float64); ``fresh`` ``(E,)`` envs on their first step;
    ``P`` ``(N, W, E)`` the state rows in the lane layout (follower, column, env: row ``(e,
    i)`` is ``P[i, :, e]``; columns :func:`af_columns`: Ĥ of every basis, ρ̂, ζ̂, κ, r, z,
    f̂, the saturated command ``u_last`` and the action ``u_last / u_max``); ``aux``
    ``(E, N, 3)``: N(κ) at the current κ (Nussbaum gain only) and the graph-mode terms
    Σ_j a_ij x̄_j2 + b_i ẏ_r and d_i; ``centres`` the fuzzy sets of every input; ``prm`` /
    ``iprm`` the gains and layout (``AF_*``). Returns False, changing nothing, when a
    measured state is NaN or inf.
    """
    if not _finite(obs, iprm[0], iprm[4]):
        return False
    m = iprm[4]
    x, zv, dv, vv = np.empty(m), np.empty((m, 1)), np.empty(1), np.empty((3, 1))
    w = np.empty(centres.shape[0])
    phi, h = np.empty(iprm[5 + m]), np.empty(iprm[5 + m])
    for e in range(P.shape[2]):
        _af_env(e, obs, fresh, P, aux, centres, prm, iprm, x, zv, dv, vv, w, phi, h)
    return True


# ------------------------------------------------------------- adaptive fuzzy, lane layout
#: envs per block of the lane kernel (one block: its state, its basis and scratch in L2)
LANE_BLOCK = 256
#: batches of at least this many envs run the lane kernel, smaller ones the per-env kernel
#: (read at every step; both use the same state layout). One serial controller step costs
#: the lane kernel 2.13x the per-env kernel's time at 1 env, 1.13x at 4, 0.75x at 8, 0.57x
#: at 16, 0.47x at 32. Below 16 envs the law is a small share of a run (the README's
#: ``mas-envs compare``, 10 seeds: ~0.1 s of 15 s saved), while compiling the lane kernel
#: costs ~10 s against ~5 s on a first run, so they keep the per-env kernel
LANE_MIN_ENVS = 16


@nb.njit(**_JIT)
def _lane_scratch(m, n_sets, n_rules, lanes):
    """The lane kernel's scratch for blocks of up to ``lanes`` envs: measured states and
    memberships of every input, the bases, the pairwise sums' running sums and stack, the
    per-lane f̂, z and d, the backstepping's scratch (then the Ĥ-law weight), the
    memberships' sweeps."""
    return (np.empty((m, lanes)), np.empty((m, n_sets, lanes)), np.empty((n_rules, lanes)),
            np.empty((8, lanes)), np.empty((64, 3), np.int64), np.empty((64, lanes)),
            np.empty((m, lanes)), np.empty((m, lanes)), np.empty(lanes), np.empty((3, lanes)),
            np.empty((6, max(lanes, n_sets))), np.empty((5, n_sets, lanes)))  # fmt: skip


@nb.njit(_nrt=False, **_JIT)  # no reference counts: nothing allocated, many views (see below)
def _af_lanes(i_, e0_, nl_, obs, fresh, P, aux, centres, uniform, prm, iprm, scratch):
    """Follower ``i``, envs ``e0 … e0+nl-1`` of :func:`adaptive_fuzzy_lanes_serial`: the
    basis, f̂, the backstepping (:func:`_af_backstep`) and the Ĥ laws, each with the envs as
    the vector lane."""
    xv, wv, phi, acc, stack, held, fk, zz, dd, vv, sc, sc2 = scratch
    wk = vv[0]  # free once _af_backstep is done
    i, e0, nl = _U(i_), _U(e0_), _U(nl_)
    ox, m = iprm[0], iprm[4]
    offsets = iprm[5 : 6 + m]
    c_f = _U(_af_cols(iprm)[4])
    for k in range(m):
        for ln in range(nl):
            xv[k, ln] = obs[e0 + ln, i, ox + k]  # widened to float64 on store
        memberships_lanes(xv[k], nl, centres, prm[AF_SIGMA], prm[AF_LO], prm[AF_HI], uniform,
                          wv[k], sc, sc2)  # fmt: skip
    grid_phis_lanes(wv, nl, m, centres.shape[0], offsets, phi)
    for k in range(m):
        dot_lanes(P, i, e0, nl, offsets[k], offsets[k + 1] - offsets[k], phi, acc, stack, held,
                  fk[k])  # fmt: skip
        for ln in range(nl):
            P[i, c_f + k, e0 + ln] = fk[k, ln]
    _af_backstep(P, i, e0, nl, obs, fresh, aux, xv, zz, dd, vv, prm, iprm)
    _af_h_laws(P, i, e0, nl, phi, zz, dd, wk, offsets, m, prm)


@nb.njit(**_JIT)
def adaptive_fuzzy_lanes_serial(obs, fresh, P, aux, centres, prm, iprm):
    """:func:`adaptive_fuzzy_step_serial` with the envs as the vector lane, in blocks of
    :data:`LANE_BLOCK`: the basis, the sums Ĥᵀφ and the Ĥ laws run over a block's envs in
    the innermost loop (a follower's column of every env is contiguous in ``P``), so LLVM
    vectorises them; the results are the same bit for bit. For batches of at least
    :data:`LANE_MIN_ENVS` envs."""
    if not _finite(obs, iprm[0], iprm[4]):
        return False
    n_agents, n_env = P.shape[0], P.shape[2]
    uniform = centres.shape[0] >= 3 and _uniform(centres)
    lanes = min(LANE_BLOCK, n_env)
    scratch = _lane_scratch(iprm[4], centres.shape[0], iprm[5 + iprm[4]], lanes)
    for i in range(n_agents):
        for e0 in range(0, n_env, lanes):
            _af_lanes(i, e0, min(lanes, n_env - e0), obs, fresh, P, aux, centres, uniform, prm,
                      iprm, scratch)  # fmt: skip
    return True


@nb.njit(parallel=True, **_JIT)
def adaptive_fuzzy_lanes_parallel(obs, fresh, P, aux, centres, prm, iprm):
    """:func:`adaptive_fuzzy_lanes_serial` with the (follower, block of envs) pairs spread
    over threads."""
    if not _finite(obs, iprm[0], iprm[4]):
        return False
    n_agents, n_env = P.shape[0], P.shape[2]
    uniform = centres.shape[0] >= 3 and _uniform(centres)
    lanes = min(LANE_BLOCK, n_env)
    blocks = (n_env + lanes - 1) // lanes
    for unit in nb.prange(n_agents * blocks):
        i, b = unit // blocks, unit % blocks
        scratch = _lane_scratch(iprm[4], centres.shape[0], iprm[5 + iprm[4]], lanes)
        e0 = b * lanes
        _af_lanes(i, e0, min(lanes, n_env - e0), obs, fresh, P, aux, centres, uniform, prm,
                  iprm, scratch)  # fmt: skip
    return True
