"""The paper's literal adaptive fuzzy sliding-mode controller (docs/model.md §6.2; paper §5,
eq. 5.5–5.7), ``global`` mode, m = 2:

    e_i = x̄_i1 − y_r,   s_i = x̄_i2 − ẏ_r + λ e_i                                         (5.5)
    u_i = (1/ρ̂_i)(−f̂_i2 − λ(f̂_i1 + x̄_i2 − ẏ_r) + ÿ_r − ζ̂_i − k s_i/(1 + |s_i|))            (5.6)
    ρ̂̇ = γ_ρ s u,  ζ̂̇ = γ_ζ s,  Ĥ̇_2 = γ_H s φ(x̄),  Ĥ̇_1 = γ_H λ s φ(x̄)                     (5.7)

φ is the paper's literal ``diagonal`` rule list over x̄ = (x̄_1, x̄_2) (11 rules, MF j on both
inputs); ρ̂ is projected onto [ρ_min, ρ_max] (required; the paper omits it) and ÿ_r, missing
from the OCR of (5.6), is included. Known defect kept on purpose: on s = 0 the error obeys
ė = −λe + f_1(x_1), so e cannot settle below about |f_1|/λ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from controllers import _kernels as kernels
from controllers import _smc_kernel as smc_kernel
from controllers.base import StateRowPolicy
from controllers.fuzzy import FuzzyBasis
from mas_envs.config.validation import GainsError, check_range, from_data
from mas_envs.core.jit import dispatch


@dataclass(frozen=True)
class SMCPaperGains:
    """Paper gains: λ = 2.5, k = 3.5, γ_ρ = 0.2, γ_ζ = 0.1, γ_H = 0.3."""

    config_error: ClassVar[type] = GainsError  # what from_data raises for a bad gain

    lam: float = 2.5
    k: float = 3.5
    gamma_rho: float = 0.2
    gamma_zeta: float = 0.1
    gamma_H: float = 0.3
    rho_min: float = 0.2
    rho_max: float = 5.0
    centres: tuple[float, ...] = tuple(float(c) for c in range(-5, 6))
    mf_sigma: float = 1.0

    def __post_init__(self) -> None:
        for name in ("lam", "k", "mf_sigma", "rho_min"):
            check_range(name, getattr(self, name), 0.0, low_open=True, error=GainsError)
        for name in ("gamma_rho", "gamma_zeta", "gamma_H"):
            check_range(name, getattr(self, name), 0.0, error=GainsError)
        check_range("rho_max", self.rho_max, self.rho_min, low_open=True, error=GainsError)


class SMCPaperController(StateRowPolicy):
    """``smc-paper``: eq. (5.5)–(5.7) as printed (see the module docstring)."""

    name = "smc-paper"

    def __init__(self, layout, scenario, n_envs: int = 1, **gains):
        if scenario.order != 2 or scenario.graph.mode != "global":
            raise ValueError(
                "smc-paper is the paper's literal m = 2, global-mode law; scenario has "
                f"order {scenario.order}, mode {scenario.graph.mode!r}"
            )
        self.gains = from_data(SMCPaperGains, gains, "gains")
        g = self.gains
        self.basis = FuzzyBasis(g.centres, g.mf_sigma, n_inputs=2, layout="diagonal")
        b = self.basis  # the diagonal basis is the 1-D basis at mean(x̄), width σ/√2
        self._centres = np.array(b.centres, dtype=np.float64)
        lo, hi = b._clip
        self._prm = kernels.params(smc_kernel.SMC_N_PRM, {
            smc_kernel.SMC_LAM: g.lam, smc_kernel.SMC_K: g.k, smc_kernel.SMC_GRHO: g.gamma_rho,
            smc_kernel.SMC_GZETA: g.gamma_zeta, smc_kernel.SMC_GH: g.gamma_H, smc_kernel.SMC_RMIN: g.rho_min,
            smc_kernel.SMC_RMAX: g.rho_max, smc_kernel.SMC_DT: scenario.control_dt, smc_kernel.SMC_UMAX: scenario.u_max,
            smc_kernel.SMC_SIGMA: b._basis_sigma, smc_kernel.SMC_LO: lo, smc_kernel.SMC_HI: hi,
        })  # fmt: skip
        self._cols = smc_kernel.smc_columns(b.n_rules)
        self._iprm = np.array([layout["x_measured"].start, layout["ref"].start], dtype=np.int64)
        super().__init__(layout, scenario, n_envs)

    # Every per-follower quantity lives in one row of ``_S`` (E, N, W) (columns:
    # ``_smc_kernel.smc_columns``); the public arrays are views of it.
    H1 = kernels.state_property("H1")
    H2 = kernels.state_property("H2")
    rho_hat = kernels.state_property("rho_hat")
    zeta_hat = kernels.state_property("zeta_hat")
    s = kernels.state_property("s")
    f_hat = kernels.state_property("f_hat")
    #: the saturated command of the last call [physical units] (E, N)
    u_last = kernels.state_property("u_last")
    _estimate_names = ("rho_hat", "zeta_hat", "s", "f_hat")

    def _step(self, obs: np.ndarray) -> None:
        """Advance the law one step (compiled, :mod:`controllers._kernels`, state updated in
        place)."""
        obs = kernels.kernel_obs(obs)
        fn = dispatch(
            smc_kernel.smc_paper_step_serial, smc_kernel.smc_paper_step_parallel, obs.shape[0]
        )
        kernels.check_finite(fn(obs, self._S, self._centres, self._prm, self._iprm), self.name)
