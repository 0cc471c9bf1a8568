"""Finite-time adaptive fuzzy dynamic-surface backstepping (MODEL.md §6.3; paper §3,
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

f̂_1 uses a 1-D basis over x̄_1; f̂_k (k >= 2) a grid basis over x̄_1..x̄_k. The filters are
discretised exactly for a held input: ``r += (1 - exp(-Δ/τ))(α - r)``. ``conventional``
(§6.4) is this controller with ρ̂ ≡ 1, ζ̂ ≡ 0 and no Nussbaum gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.base import Policy
from controllers.fuzzy import FuzzyBasis
from controllers.nussbaum import clip_kappa, get_nussbaum
from mas_envs.config._data import ScenarioError, check_range


@dataclass(frozen=True)
class AdaptiveFuzzyGains:
    """Gains of :class:`AdaptiveFuzzyController` (defaults: MODEL.md §6.3 starting gains).

    ``c``: backstepping gains c_k (one value for every k); ``c_f``, ``p``: finite-time term
    ``c_f sig(z)^p`` (0 < p < 1); ``tau``: filter time constant [s]; ``gamma_*``: adaptation
    rates; ``sigma_*``: leakage; ``rho_min``/``rho_max``: projection of ρ̂; ``centres``/``mf_sigma``:
    fuzzy sets per input; ``compensate_faults``: estimate ρ̂, ζ̂ (off = ``conventional``);
    ``nussbaum``: None (known direction) or a Nussbaum function name (``exp-cos``,
    ``square-cos``); ``kappa_bound``: |κ| bound (None: the function's own).
    """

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
            check_range(name, getattr(self, name), 0.0, low_open=True)
        for name in ("c_f", "gamma_H", "gamma_rho", "gamma_zeta", "gamma_kappa"):
            check_range(name, getattr(self, name), 0.0)
        for name in ("sigma_H", "sigma_rho", "sigma_zeta"):
            check_range(name, getattr(self, name), 0.0)
        check_range("p", self.p, 0.0, 1.0, low_open=True)
        check_range("rho_min", self.rho_min, 0.0, low_open=True)
        if self.rho_max <= self.rho_min:
            raise ScenarioError(f"rho_max = {self.rho_max} must exceed rho_min = {self.rho_min}")
        if self.nussbaum is not None:
            get_nussbaum(self.nussbaum)


def sig(z: np.ndarray, p: float) -> np.ndarray:
    """``sig(z)^p = sign(z)·|z|^p``."""
    return np.sign(z) * np.abs(z) ** p


class AdaptiveFuzzyController(Policy):
    """The paper's controller (``adaptive-fuzzy``); see the module docstring."""

    name = "adaptive-fuzzy"
    gains_class = AdaptiveFuzzyGains

    def __init__(self, layout, scenario, n_envs: int = 1, **gains):
        from mas_envs.config._data import from_data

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
        super().__init__(layout, scenario, n_envs)

    def _alloc(self, n_envs: int) -> None:
        N, m = self.n_agents, self.m
        self.H = [np.zeros((n_envs, N, b.n_rules)) for b in self.bases]
        self.rho_hat = np.ones((n_envs, N))
        self.zeta_hat = np.zeros((n_envs, N))
        self.kappa = np.zeros((n_envs, N))
        self.r = np.zeros((n_envs, N, max(m - 1, 1)))  # filtered virtual controls r_1..r_{m-1}
        self.z = np.zeros((n_envs, N, m))
        self.f_hat = np.zeros((n_envs, N, m))
        self.u_last = np.zeros((n_envs, N))

    def _reset_state(self, mask: np.ndarray) -> None:
        for H in self.H:
            H[mask] = 0.0
        self.rho_hat[mask] = 1.0
        self.zeta_hat[mask] = 0.0
        self.kappa[mask] = 0.0
        self.r[mask] = 0.0
        self.z[mask] = 0.0
        self.f_hat[mask] = 0.0
        self.u_last[mask] = 0.0

    # ------------------------------------------------------------------ law
    def _first_alpha(self, obs, z1, x1_fhat):
        g = self.gains
        ref = self.obs_field(obs, "ref")
        robust = -g.c * z1 - g.c_f * sig(z1, g.p)
        if not self.graph_mode:
            return robust + ref[..., 1] - x1_fhat, np.ones_like(z1)
        a = self.obs_field(obs, "neighbour_weights")  # (E, N, N)
        b = self.obs_field(obs, "leader_weight")[..., 0]
        neigh = self.obs_field(obs, "neighbour_states").reshape(
            obs.shape[0], self.n_agents, self.n_agents, self.m
        )
        d = a.sum(-1) + b
        coupling = (a * neigh[..., 1]).sum(-1) + b * ref[..., 1]  # eq. (3.4)
        return (robust + coupling) / d - x1_fhat, d

    def _control(self, obs: np.ndarray) -> np.ndarray:
        g, m, dt = self.gains, self.m, self.dt
        x = self.obs_field(obs, "x_measured")  # (E, N, m)
        fresh = self._fresh
        phis = [self.bases[k](x[..., : k + 1]) for k in range(m)]
        f_hat = np.stack([(self.H[k] * phis[k]).sum(-1) for k in range(m)], axis=-1)
        z = np.empty_like(x)
        z[..., 0] = self.obs_field(obs, "error_measured")[..., 0]
        alpha, d_i = self._first_alpha(obs, z[..., 0], f_hat[..., 0])
        r_dot = np.zeros_like(self.r)
        r_new = self.r.copy()
        for k in range(1, m):  # steps 2..m: z_k, then α_k (k < m) or v (k = m)
            r_prev = np.where(fresh[:, None], alpha, self.r[..., k - 1])  # r(0) = α(0)
            r_dot[..., k - 1] = (alpha - r_prev) / g.tau
            r_new[..., k - 1] = r_prev + self._alpha_gain * (alpha - r_prev)
            z[..., k] = x[..., k] - r_prev
            coupling = (d_i if k == 1 else 1.0) * z[..., k - 1]
            alpha = (
                -g.c * z[..., k]
                - g.c_f * sig(z[..., k], g.p)
                - coupling
                - f_hat[..., k]
                + r_dot[..., k - 1]
            )
        zm = z[..., m - 1]
        v = alpha - (self.zeta_hat if g.compensate_faults else 0.0)
        # with a Nussbaum gain N(κ) absorbs the whole unknown coefficient d·ρ, so ρ̂ stays 1
        estimate_rho = g.compensate_faults and self._nussbaum is None
        rho = self.rho_hat if estimate_rho else 1.0
        if self._nussbaum is not None:
            u = self._nussbaum(self.kappa) * v / rho
            drive = zm * v
            if g.kappa_normalised:  # bounded adaptation rate |κ̇| < γ_κ (MODEL.md silent; docs)
                drive = drive / (1.0 + np.abs(drive))
            self.kappa = clip_kappa(self.kappa + dt * g.gamma_kappa * drive, self._kappa_bound)
        else:
            u = v / rho
        u_sat = np.clip(u, -self.u_max, self.u_max)
        # adaptive laws, Euler step of length Δ (σ-modification)
        for k in range(m):
            w = (d_i if (k == 0 and self.graph_mode) else 1.0) * z[..., k]
            self.H[k] += dt * (g.gamma_H * w[..., None] * phis[k] - g.sigma_H * self.H[k])
        if estimate_rho:
            self.rho_hat = np.clip(
                self.rho_hat + dt * (g.gamma_rho * zm * u_sat - g.sigma_rho * (self.rho_hat - 1.0)),
                g.rho_min,
                g.rho_max,
            )
        if g.compensate_faults:
            self.zeta_hat = self.zeta_hat + dt * (g.gamma_zeta * zm - g.sigma_zeta * self.zeta_hat)
        self.r = r_new
        self.z, self.f_hat, self.u_last = z, f_hat, u_sat
        return u_sat

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        return {
            "rho_hat": self.rho_hat.copy(),
            "zeta_hat": self.zeta_hat.copy(),
            "kappa": self.kappa.copy(),
            "z": self.z.copy(),
            "f_hat": self.f_hat.copy(),
            "r": self.r.copy(),
        }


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
