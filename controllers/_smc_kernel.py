"""Compiled per-step law of the paper's literal sliding-mode controller, eq. (5.5)–(5.7)
(docs/model.md §6.2, :mod:`controllers.smc_paper`): :func:`smc_paper_step_serial` and its
``parallel=True`` build, over state rows ``(E, N, W)`` (:func:`smc_columns`). The fuzzy basis
and the sums are :mod:`controllers._basis_kernel`'s, evaluated as in
:mod:`controllers._kernels`, so a batch of E envs gives bit for bit E single-env runs."""

from __future__ import annotations

import numba as nb
import numpy as np

from controllers._basis_kernel import dot, memberships
from controllers._kernels import _columns, _finite
from mas_envs.core.jit import JIT as _JIT  # the project's numba settings (mas_envs.core.jit)

# smc-paper: float parameters (SMC_*), ``iprm`` = (offset of x_measured, of ref), state row
SMC_LAM, SMC_K, SMC_GRHO, SMC_GZETA, SMC_GH, SMC_RMIN, SMC_RMAX, SMC_DT, SMC_UMAX = range(9)
SMC_SIGMA, SMC_LO, SMC_HI = range(9, 12)
SMC_N_PRM = 12


def smc_columns(n_rules: int) -> dict[str, int | slice]:
    """Columns of the smc-paper state row (int: scalar, slice: vector)."""
    names = [("H1", n_rules), ("H2", n_rules), ("rho_hat", None), ("zeta_hat", None),
             ("s", None), ("f_hat", 2), ("u_last", None), ("act", None)]  # fmt: skip
    return _columns(names)


@nb.njit(inline="always", **_JIT)
def _smc_env(e, obs, S, centres, prm, iprm):
    """One control step of env ``e``; see :func:`smc_paper_step_serial`."""
    n_agents, L = S.shape[1], centres.shape[0]
    ox, oref = iprm[0], iprm[1]
    c_rho = 2 * L  # state row columns, as smc_columns(L)
    c_zeta, c_s, c_f, c_u = c_rho + 1, c_rho + 2, c_rho + 3, c_rho + 5
    lam, k_s, dt, u_max = prm[SMC_LAM], prm[SMC_K], prm[SMC_DT], prm[SMC_UMAX]
    phi = np.empty(2 * L)  # the same φ for both estimates, at the offsets of Ĥ_1 and Ĥ_2
    for i in range(n_agents):
        row = S[e, i]  # Ĥ_1 | Ĥ_2 | ρ̂ ζ̂ s | f̂_1 f̂_2 | u act
        x1, x2 = np.float64(obs[e, i, ox]), np.float64(obs[e, i, ox + 1])  # float() keeps f32
        y, y_d = np.float64(obs[e, i, oref]), np.float64(obs[e, i, oref + 1])
        y_dd = np.float64(obs[e, i, oref + 2])
        s = x2 - y_d + lam * (x1 - y)  # (5.5)
        # the paper's diagonal rule list = the 1-D basis at mean(x̄) (controllers.fuzzy)
        memberships(x1 / 2 + x2 / 2, centres, prm[SMC_SIGMA], prm[SMC_LO], prm[SMC_HI], phi)
        for j in range(L):
            phi[L + j] = phi[j]
        f1 = dot(row, phi, np.int64(0), L)  # int64, not Literal[int]: the one dot build
        f2 = dot(row, phi, L, L)
        u = -f2 - lam * (f1 + x2 - y_d) + y_dd - row[c_zeta] - k_s * s / (1.0 + abs(s))
        u = u / row[c_rho]  # (5.6)
        if u < -u_max:
            u = -u_max
        elif u > u_max:
            u = u_max
        rh = row[c_rho] + dt * prm[SMC_GRHO] * s * u  # (5.7), projected
        row[c_rho] = min(max(rh, prm[SMC_RMIN]), prm[SMC_RMAX]) if rh == rh else rh
        row[c_zeta] = row[c_zeta] + dt * prm[SMC_GZETA] * s
        g1 = dt * prm[SMC_GH] * lam * s
        g2 = dt * prm[SMC_GH] * s
        for j in range(L):
            row[j] = row[j] + g1 * phi[j]
            row[L + j] = row[L + j] + g2 * phi[j]
        row[c_s] = s
        row[c_f] = f1
        row[c_f + 1] = f2
        row[c_u] = u
        a = u / u_max
        row[c_u + 1] = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


@nb.njit(**_JIT)
def smc_paper_step_serial(obs, S, centres, prm, iprm):
    """One step of eq. (5.5)–(5.7) for every (env, follower), state rows ``S`` ``(E, N, W)``
    (:func:`smc_columns`) updated in place; ``prm`` / ``iprm``: gains and layout (``SMC_*``).
    Returns False, changing nothing, when a measured state is NaN or inf."""
    if not _finite(obs, iprm[0], np.int64(2)):  # int64, not Literal[int]: one _finite build
        return False
    for e in range(S.shape[0]):
        _smc_env(e, obs, S, centres, prm, iprm)
    return True


@nb.njit(parallel=True, **_JIT)
def smc_paper_step_parallel(obs, S, centres, prm, iprm):
    """:func:`smc_paper_step_serial` with the envs spread over threads."""
    if not _finite(obs, iprm[0], np.int64(2)):
        return False
    for e in nb.prange(S.shape[0]):
        _smc_env(e, obs, S, centres, prm, iprm)
    return True
