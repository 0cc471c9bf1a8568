"""Follower plant in strict-feedback form (docs/model.md §1; paper eq. 2.1, example eq. 5.1).

    ẋ_ik = x_i,k+1 + f_ik(x_i1..x_ik) + w_ik(t)      k = 1..m-1
    ẋ_im = f_im(x_i) + u_i^applied + w_im(t)

Each ``f_ik`` is a sum of :class:`PlantTerm` s, each reading one state ``x_ij`` (``j <= k``,
any ``j`` for ``k = m``). The paper's example is ``f_i1 = x_i1 sin(3 x_i1)``,
``f_i2 = x_i2 cos(x_i2)``. The terms are compiled to arrays that the integration kernel
(:mod:`mas_envs.core.kernel`) evaluates; :func:`evaluate_f` is the plain-numpy twin used by
the documentation and the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mas_envs.config.validation import ScenarioError, check_choice, check_finite, check_range

#: THE table of plant-term kinds: name -> (kernel code, formula, numpy evaluation). The codes
#: drive the kernel (mas_envs/core/kernel.py reads the ``CODE_*`` constants below), the
#: formulas the documentation (docs/model.md §1) and the numpy twin :func:`evaluate_term`.
TERM_KINDS = {
    "x_sin": (1, "coef * x_j * sin(freq * x_j)", lambda c, f, x: c * x * np.sin(f * x)),
    "x_cos": (2, "coef * x_j * cos(freq * x_j)", lambda c, f, x: c * x * np.cos(f * x)),
    "linear": (3, "coef * x_j", lambda c, f, x: c * x),
    "sin": (4, "coef * sin(freq * x_j)", lambda c, f, x: c * np.sin(f * x)),
    "cubic": (5, "coef * x_j**3", lambda c, f, x: c * x**3),
    "tanh": (6, "coef * tanh(freq * x_j)", lambda c, f, x: c * np.tanh(f * x)),
}
TERM_CODES = {k: v[0] for k, v in TERM_KINDS.items()}  # 0 means "no term"
TERM_FORMULAS = {k: v[1] for k, v in TERM_KINDS.items()}
CODE_X_SIN, CODE_X_COS, CODE_LINEAR, CODE_SIN, CODE_CUBIC, CODE_TANH = TERM_CODES.values()
#: codes whose evaluation takes a sin/cos/tanh of ``freq * x_j`` (the kernel's fast-range test)
TRIG_CODES = (CODE_X_SIN, CODE_X_COS, CODE_SIN, CODE_TANH)


@dataclass(frozen=True)
class PlantTerm:
    """One additive term of ``f_ik``; ``input`` is the 1-based state index j it reads."""

    kind: str = "x_sin"
    coef: float = 1.0
    freq: float = 1.0
    input: int = 1

    def __post_init__(self) -> None:
        check_choice("plant term kind", self.kind, list(TERM_CODES))
        check_finite("plant term coef", self.coef)
        check_finite("plant term freq", self.freq)
        check_range("plant term input", self.input, 1)


@dataclass(frozen=True)
class AgentPlant:
    """Heterogeneous override: follower ``agent`` (1-based) uses its own ``f``."""

    agent: int = 1
    f: tuple[tuple[PlantTerm, ...], ...] = ()

    def __post_init__(self) -> None:
        check_range("plant.heterogeneous agent", self.agent, 1)


@dataclass(frozen=True)
class Disturbance:
    """Bounded external disturbance ``w_ik(t) = amplitude * sin(freq t + phase)``."""

    state: int = 2
    amplitude: float = 0.0
    freq: float = 1.0
    phase: float = 0.0
    agents: tuple[int, ...] = ()  # empty: every follower

    def __post_init__(self) -> None:
        check_range("disturbance state", self.state, 1)
        for name in ("amplitude", "freq", "phase"):
            check_finite(f"disturbance {name}", getattr(self, name))


PAPER_F: tuple[tuple[PlantTerm, ...], ...] = (
    (PlantTerm("x_sin", 1.0, 3.0, 1),),  # f_i1 = x_i1 sin(3 x_i1)   eq. (5.1)
    (PlantTerm("x_cos", 1.0, 1.0, 2),),  # f_i2 = x_i2 cos(x_i2)     eq. (5.1)
)


@dataclass(frozen=True)
class PlantConfig:
    """Plant of every follower: order ``m``, the ``f_ik`` (one tuple of terms per k),
    optional per-follower overrides and disturbances."""

    order: int = 2
    f: tuple[tuple[PlantTerm, ...], ...] = PAPER_F
    heterogeneous: tuple[AgentPlant, ...] = ()
    disturbances: tuple[Disturbance, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.order, int) or self.order < 2:
            raise ScenarioError(
                f"plant.order = {self.order!r} is not allowed; allowed: an integer >= 2"
            )
        _check_f("plant.f", self.f, self.order)
        for h in self.heterogeneous:
            _check_f(f"plant.heterogeneous[agent={h.agent}].f", h.f, self.order)
        for d in self.disturbances:
            if d.state > self.order:
                raise ScenarioError(
                    f"plant.disturbances state = {d.state} is out of range; allowed: 1..{self.order}"
                )

    def functions_for(self, agent: int) -> tuple[tuple[PlantTerm, ...], ...]:
        """The ``f`` of follower ``agent`` (1-based)."""
        for h in self.heterogeneous:
            if h.agent == agent:
                return h.f
        return self.f


def _check_f(name: str, f: tuple, order: int) -> None:
    if len(f) != order:
        raise ScenarioError(
            f"{name} has {len(f)} entries but plant.order = {order}; give one list of terms per state"
        )
    for k, terms in enumerate(f, start=1):
        for term in terms:
            limit = order if k == order else k
            if term.input > limit:
                raise ScenarioError(
                    f"{name}[{k - 1}] reads x_{term.input} but f_i{k} may only depend on "
                    f"x_1..x_{limit} (strict-feedback form, eq. 2.1)"
                )


def compile_plant(cfg: PlantConfig, n_agents: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arrays for the kernel: term codes ``(N, m, K)``, term params ``(N, m, K, 3)`` =
    (coef, freq, 0-based input) and disturbance params ``(N, m, Kw, 3)`` =
    (amplitude, freq, phase)."""
    m = cfg.order
    for h in cfg.heterogeneous:
        if h.agent > n_agents:
            raise ScenarioError(
                f"plant.heterogeneous agent = {h.agent} is out of range; allowed: 1..{n_agents}"
            )
    per_agent = [cfg.functions_for(i + 1) for i in range(n_agents)]
    k_max = max(1, max(len(terms) for f in per_agent for terms in f))
    codes = np.zeros((n_agents, m, k_max), dtype=np.int64)
    params = np.zeros((n_agents, m, k_max, 3))
    for i, f in enumerate(per_agent):
        for k, terms in enumerate(f):
            for q, term in enumerate(terms):
                codes[i, k, q] = TERM_CODES[term.kind]
                params[i, k, q] = (term.coef, term.freq, term.input - 1)
    kw = max(1, _count_max(cfg.disturbances, n_agents, m))
    dist = np.zeros((n_agents, m, kw, 3))
    fill = np.zeros((n_agents, m), dtype=int)
    for d in cfg.disturbances:
        agents = d.agents or tuple(range(1, n_agents + 1))
        for a in agents:
            if not 1 <= a <= n_agents:
                raise ScenarioError(f"disturbance agents contains {a}; allowed: 1..{n_agents}")
            i, k = a - 1, d.state - 1
            dist[i, k, fill[i, k]] = (d.amplitude, d.freq, d.phase)
            fill[i, k] += 1
    return codes, params, dist


def _count_max(dists: tuple[Disturbance, ...], n: int, m: int) -> int:
    count = np.zeros((n, m), dtype=int)
    for d in dists:
        for a in d.agents or tuple(range(1, n + 1)):
            if 1 <= a <= n:
                count[a - 1, d.state - 1] += 1
    return int(count.max()) if count.size else 0


def evaluate_term(kind: str, coef: float, freq: float, xj: np.ndarray) -> np.ndarray:
    """One term in numpy (:data:`TERM_KINDS`)."""
    return TERM_KINDS[kind][2](coef, freq, np.asarray(xj, dtype=float))


def evaluate_f(cfg: PlantConfig, agent: int, k: int, x: np.ndarray) -> np.ndarray:
    """``f_ik(x)`` for follower ``agent`` (1-based) and state ``k`` (1-based); ``x`` is
    ``(..., m)``."""
    out = np.zeros(x.shape[:-1])
    for term in cfg.functions_for(agent)[k - 1]:
        out = out + evaluate_term(term.kind, term.coef, term.freq, x[..., term.input - 1])
    return out
