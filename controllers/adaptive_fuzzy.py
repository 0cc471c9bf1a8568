"""Finite-time adaptive fuzzy dynamic-surface backstepping (docs/model.md §6.3; paper §3,
eq. 3.1–3.36), with actuator gain/bias fault estimation and an optional Nussbaum gain for an
unknown control direction (eq. 3.35). Per follower i, order m:

    z_1 = e_i (global) or ε_i (graph, eq. 3.1)
    α_1 = -c_1 z_1 - c_f sig(z_1)^p - f̂_1(x̄_1) + ẏ_r                                  (global)
    α_1 = (-c_1 ε - c_f sig(ε)^p + Σ_j a_ij x̄_j2 + b_i ẏ_r) / d_i - f̂_1(x̄_1)         (graph, eq. 3.4)
    τ ṙ_k + r_k = α_k,  r_k(0) = α_k(0),  ṙ_k = (α_k - r_k)/τ                         (eq. 3.18)
    z_k = x̄_k - r_{k-1};  α_k = -c_k z_k - c_f sig(z_k)^p - g_k z_{k-1} - f̂_k + ṙ_{k-1}
    v   = -c_m z_m - c_f sig(z_m)^p - g_m z_{m-1} - f̂_m(x̄) - ζ̂ + ṙ_{m-1}
    u   = v / ρ̂    or    u = N(κ) v / ρ̂,  κ̇ = γ_κ z_m v                               (eq. 3.35)

with ``g_2 = d_i`` in graph mode (the first error's dynamics carry ``d_i z_2``) and 1 otherwise.
Adaptive laws with σ-modification (3.14, 3.24, 3.31–3.33), Euler steps of length Δ:

    Ĥ̇_k = γ_H w_k z_k φ_k − σ_H Ĥ_k   (w_1 = d_i in graph mode, else 1)
    ρ̂̇  = γ_ρ z_m u − σ_ρ (ρ̂ − 1),  projected onto [ρ_min, ρ_max]
    ζ̂̇  = γ_ζ z_m − σ_ζ ζ̂

f̂_1 uses a 1-D basis over x̄_1; f̂_k (k >= 2) a grid basis over x̄_1..x̄kernels. The filters are
discretised exactly for a held input: ``r += (1 - exp(-Δ/τ))(α - r)``. ``conventional``
(§6.4) is this controller with ρ̂ ≡ 1, ζ̂ ≡ 0 and no Nussbaum gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from controllers import _kernels as kernels
from controllers.base import StateRowPolicy
from controllers.fuzzy import FuzzyBasis
from controllers.nussbaum import clip_kappa, get_nussbaum
from mas_envs.config.validation import GainsError, check_range
from mas_envs.core.jit import dispatch


@dataclass(frozen=True)
class AdaptiveFuzzyGains:
    """Gains of :class:`AdaptiveFuzzyController` (defaults: docs/model.md §6.3 starting gains).

    ``c``: backstepping gains c_k (one value for every k); ``c_f``, ``p``: finite-time term
    ``c_f sig(z)^p`` (0 < p < 1); ``tau``: filter time constant [s]; ``gamma_*``: adaptation
    rates; ``sigma_*``: leakage; ``rho_min``/``rho_max``: projection of ρ̂; ``centres``/``mf_sigma``:
    fuzzy sets per input; ``compensate_faults``: estimate ρ̂, ζ̂ (off = ``conventional``);
    ``nussbaum``: None (known direction) or a Nussbaum function name (``exp-cos``,
    ``square-cos``); ``kappa_bound``: |κ| bound (None: the function's own).
    """

    config_error: ClassVar[type] = GainsError  # what from_data raises for a bad gain

    c: float = 3.0
    c_f: float = 1.0
    p: float = 0.6
    tau: float = 0.02
    gamma_H: float = 2.0
    gamma_rho: float = 0.2
    gamma_zeta: float = 0.5
    sigma_H: float = 0.01
    sigma_rho: float = 0.01
    sigma_zeta: float = 0.01
    gamma_kappa: float = 0.2
    rho_min: float = 0.2
    rho_max: float = 5.0
    centres: tuple[float, ...] = tuple(float(c) for c in range(-5, 6))
    mf_sigma: float = 1.0
    compensate_faults: bool = True
    nussbaum: str | None = None
    kappa_bound: float | None = None
    kappa_normalised: bool = False

    def __post_init__(self) -> None:
        for name in ("c", "tau", "mf_sigma"):
            check_range(name, getattr(self, name), 0.0, low_open=True, error=GainsError)
        for name in ("c_f", "gamma_H", "gamma_rho", "gamma_zeta", "gamma_kappa"):
            check_range(name, getattr(self, name), 0.0, error=GainsError)
        for name in ("sigma_H", "sigma_rho", "sigma_zeta"):
            check_range(name, getattr(self, name), 0.0, error=GainsError)
        check_range("p", self.p, 0.0, 1.0, low_open=True, error=GainsError)
        check_range("rho_min", self.rho_min, 0.0, low_open=True, error=GainsError)
        if self.rho_max <= self.rho_min:
            raise GainsError(f"rho_max = {self.rho_max} must exceed rho_min = {self.rho_min}")
        if self.nussbaum is not None:
            get_nussbaum(self.nussbaum)


class AdaptiveFuzzyController(StateRowPolicy):
    """The paper's controller (``adaptive-fuzzy``); see the module docstring.

    The per-step law runs in one compiled kernel (:mod:`controllers._kernels`) over every
    (env, follower), updating ``H`` (a list of ``(E, N, rules_k)`` views into one buffer),
    ``rho_hat``, ``zeta_hat``, ``kappa``, ``r``, ``z``, ``f_hat`` and ``u_last`` in place.
    The buffer is stored in the kernels' lane layout ``(N, W, E)`` (``_P``); the state rows
    ``_S`` ``(E, N, W)`` and every public array are views of it.
    """

    name = "adaptive-fuzzy"
    gains_class = AdaptiveFuzzyGains

    def __init__(self, layout, scenario, n_envs: int = 1, **gains):
        from mas_envs.config.validation import from_data

        self.gains = (
            gains
            if isinstance(gains, AdaptiveFuzzyGains)
            else from_data(AdaptiveFuzzyGains, gains, "gains")
        )
        g = self.gains
        m = scenario.order
        self.graph_mode = scenario.graph.mode == "graph"
        self.bases = [
            FuzzyBasis(g.centres, g.mf_sigma, n_inputs=k, layout="grid") for k in range(1, m + 1)
        ]
        self._alpha_gain = 1.0 - math.exp(-scenario.control_dt / g.tau)
        self._nussbaum = get_nussbaum(g.nussbaum) if g.nussbaum else None
        self._kappa_bound = g.kappa_bound or (self._nussbaum.kappa_bound if self._nussbaum else 0.0)
        if self._nussbaum is not None:
            clip_kappa(0.0, self._kappa_bound)  # a bad bound fails here, not at the first step
        # with a Nussbaum gain N(κ) absorbs the whole unknown coefficient d·ρ, so ρ̂ stays 1
        estimate_rho = g.compensate_faults and self._nussbaum is None
        b0 = self.bases[0]  # every grid basis shares the per-input sets, width and clip range
        self._centres = np.array(b0.centres, dtype=np.float64)
        lo, hi = b0._clip
        self._prm = kernels.params(kernels.AF_N_PRM, {
            kernels.AF_C: g.c, kernels.AF_CF: g.c_f, kernels.AF_P: g.p, kernels.AF_TAU: g.tau,
            kernels.AF_ALPHA_GAIN: self._alpha_gain, kernels.AF_GH: g.gamma_H, kernels.AF_GRHO: g.gamma_rho,
            kernels.AF_GZETA: g.gamma_zeta, kernels.AF_SH: g.sigma_H, kernels.AF_SRHO: g.sigma_rho,
            kernels.AF_SZETA: g.sigma_zeta, kernels.AF_GKAPPA: g.gamma_kappa, kernels.AF_RMIN: g.rho_min,
            kernels.AF_RMAX: g.rho_max, kernels.AF_DT: scenario.control_dt, kernels.AF_UMAX: scenario.u_max,
            kernels.AF_KBOUND: self._kappa_bound, kernels.AF_SIGMA: b0._basis_sigma, kernels.AF_LO: lo,
            kernels.AF_HI: hi,
        })  # fmt: skip
        flags = (
            kernels.AF_GRAPH * self.graph_mode
            + kernels.AF_COMPENSATE * bool(g.compensate_faults)
            + kernels.AF_EST_RHO * bool(estimate_rho)
            + kernels.AF_NUSSBAUM * (self._nussbaum is not None)
            + kernels.AF_KAPPA_NORM * bool(g.kappa_normalised)
        )
        offsets = np.cumsum([0] + [b.n_rules for b in self.bases])
        self._cols = kernels.af_columns(m, int(offsets[-1]))
        self._h_slices = [slice(int(offsets[k]), int(offsets[k + 1])) for k in range(m)]
        lay = layout
        self._iprm = np.array(
            [lay["x_measured"].start, lay["ref"].start, lay["error_measured"].start, flags, m,
             *offsets],
            dtype=np.int64,
        )  # fmt: skip
        super().__init__(layout, scenario, n_envs)

    # ------------------------------------------------------------------ state
    # Every per-follower quantity lives in one row of ``_S`` (E, N, W) (columns:
    # ``_kernels.af_columns``), a view of the lane-layout buffer ``_P`` (N, W, E) the kernels
    # take; the public arrays are views of it.
    def _alloc(self, n_envs: int) -> None:
        super()._alloc(n_envs)
        self._P = np.ascontiguousarray(self._S.transpose(1, 2, 0))
        self._S = self._P.transpose(2, 0, 1)
        self._aux = np.zeros((n_envs, self.n_agents, 3))
        self._H_views = tuple(self._S[..., sl] for sl in self._h_slices)
        self.H = list(self._H_views)

    def _reset_state(self, mask: np.ndarray) -> None:
        self._sync_H()
        super()._reset_state(mask)

    def _sync_H(self) -> None:
        """Keep ``self.H`` the kernel's buffer if a caller replaced one of its arrays."""
        H, views = self.H, self._H_views
        ok = len(H) == len(views)
        if ok:
            for a, b in zip(H, views):
                if a is not b:
                    ok = False
                    break
        if not ok:
            for k, view in enumerate(views):
                view[...] = H[k]
            self.H = list(views)

    def __getstate__(self) -> dict:  # copies / pickles rebuild the views of their own buffer
        self._sync_H()
        state = dict(self.__dict__)
        del state["H"], state["_H_views"], state["_S"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._S = self._P.transpose(2, 0, 1)
        self._H_views = tuple(self._S[..., sl] for sl in self._h_slices)
        self.H = list(self._H_views)

    rho_hat = kernels.state_property("rho_hat")
    zeta_hat = kernels.state_property("zeta_hat")
    kappa = kernels.state_property("kappa")
    #: filtered virtual controls r_1..r_{m-1} (E, N, max(m - 1, 1))
    r = kernels.state_property("r")
    z = kernels.state_property("z")
    f_hat = kernels.state_property("f_hat")
    #: the saturated command of the last call [physical units] (E, N)
    u_last = kernels.state_property("u_last")
    _estimate_names = ("rho_hat", "zeta_hat", "kappa", "z", "f_hat", "r")

    # ------------------------------------------------------------------ law
    def _graph_terms(self, obs: np.ndarray) -> None:
        """Graph mode, eq. (3.4), into ``_aux``: ``Σ_j a_ij x̄_j2 + b_i ẏ_r`` and
        ``d_i = Σ_j a_ij + b_i`` from what follower i received."""
        ref = self.obs_field(obs, "ref")
        coupled, deg, b = self.neighbour_terms(obs, 1)
        self._aux[..., kernels.AUX_COUP] = coupled + b * ref[..., 1]
        self._aux[..., kernels.AUX_D] = deg + b

    def _step(self, obs: np.ndarray) -> None:
        """Advance the law one step (state and ``u_last`` updated in place)."""
        obs = kernels.kernel_obs(obs)
        self._sync_H()
        if self.graph_mode:
            self._graph_terms(obs)
        if self._nussbaum is not None:
            self._aux[..., kernels.AUX_NUSS] = self._nussbaum(self.kappa)
        n = obs.shape[0]
        if n < kernels.LANE_MIN_ENVS:
            fn = kernels.adaptive_fuzzy_step_serial
        else:
            fn = dispatch(
                kernels.adaptive_fuzzy_lanes_serial, kernels.adaptive_fuzzy_lanes_parallel, n
            )
        kernels.check_finite(
            fn(obs, self._fresh, self._P, self._aux, self._centres, self._prm, self._iprm),
            self.name,
        )

    @property
    def nussbaum(self):
        """The law's :class:`~controllers.nussbaum.NussbaumFunction` (None: a known direction)."""
        return self._nussbaum

    def direction_margin(self) -> np.ndarray:
        """``(E, N)``: how far each follower's κ is from a zero of its Nussbaum gain N(κ)
        (eq. 3.35: where the gain vanishes or changes sign), i.e. how settled the control
        direction the law assumes is (0 where N(κ) = 0). Only for a law with a Nussbaum gain."""
        if self._nussbaum is None:
            raise ValueError(f"{self.name} has no Nussbaum gain: it has no direction margin")
        return self._nussbaum.zero_distance(self.kappa)


class NussbaumAdaptiveFuzzyController(AdaptiveFuzzyController):
    """``adaptive-fuzzy-nussbaum``: unknown control direction (eq. 3.35), N(κ) = exp(κ²/2)cos(πκ/2)."""

    name = "adaptive-fuzzy-nussbaum"
    #: tuned on reversed-direction (docs/reproduction.md): a slower κ keeps it from crossing
    #: N's first zero when the direction is right; stronger leakage forgets the estimates
    #: learned while the direction was still wrong
    DEFAULTS = {"nussbaum": "exp-cos", "gamma_kappa": 0.05, "sigma_zeta": 1.0, "sigma_H": 0.3}

    def __init__(self, layout, scenario, n_envs: int = 1, **gains):
        gains = {**self.DEFAULTS, **gains}
        super().__init__(layout, scenario, n_envs, **gains)


class ConventionalController(AdaptiveFuzzyController):
    """``conventional`` (§6.4): fault compensation and attack awareness off (ρ̂ ≡ 1, ζ̂ ≡ 0,
    no Nussbaum) — a labelled stand-in for the paper's unspecified "Li & Wang (2020)"."""

    name = "conventional"

    def __init__(self, layout, scenario, n_envs: int = 1, **gains):
        gains.setdefault("compensate_faults", False)
        if gains.get("compensate_faults") or gains.get("nussbaum"):
            raise ValueError(
                "conventional has fault compensation and the Nussbaum gain off by definition"
            )
        super().__init__(layout, scenario, n_envs, **gains)
