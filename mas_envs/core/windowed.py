"""Shared machinery of time-windowed, per-agent, optionally randomised components.

Faults (§3) and attacks (§4) all follow one pattern: a frozen dataclass of numeric
parameters, a set of attacked followers, an active window ``[onset, end)``, and an optional
``randomize`` mapping ``field -> (low, high)`` whose fields are redrawn uniformly per episode,
per env and per follower from the generator passed at reset. Each subclass turns its
parameters into a fixed-width row of "generic" coefficients that the kernel evaluates.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numba as nb
import numpy as np

from mas_envs.config.validation import ScenarioError, check_range, did_you_mean
from mas_envs.core.jit import JIT_INLINE


def in_window(onset, end, t):
    """THE window rule of every fault and attack: active on the half-open ``[onset, end)``.

    ``t`` is the midpoint of what the value acts on: inside the integrator the midpoint of the
    Runge-Kutta substep (so a step that ends exactly at an onset is integrated with the
    pre-onset value, and one that starts there with the post-onset value); for a sensor
    reading or a link at a control instant ``t_k``, that instant (a reading has no duration).
    The paper's deception interval ``10 <= t <= 18`` therefore deceives the readings at
    ``t = 10.00 … 17.99``.
    Works on scalars (numba kernels, through :data:`in_window_jit`) and numpy arrays alike.
    """
    return (onset <= t) & (t < end)


#: :func:`in_window` compiled for the numba kernels (inlined: vectorises inside env loops)
in_window_jit = nb.njit(**JIT_INLINE)(in_window)


@dataclass(frozen=True)
class WindowedComponent:
    """Base: ``agents`` (1-based; empty = every follower), window ``[onset, end)``."""

    agents: tuple[int, ...] = ()
    onset: float = 0.0
    end: float = math.inf
    randomize: dict[str, tuple[float, float]] = field(default_factory=dict)

    kind: ClassVar[str] = "?"
    #: names of the generic coefficients this family produces (row layout)
    generic: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        label = f"{self.kind}"
        check_range(f"{label} onset", self.onset, 0.0)
        check_range(f"{label} end", self.end, 0.0, allow_inf=True)
        if self.end <= self.onset:
            raise ScenarioError(
                f"{label} end = {self.end} must be greater than onset = {self.onset}"
            )
        for a in self.agents:
            if isinstance(a, bool) or not isinstance(a, int) or a < 1:
                raise ScenarioError(f"{label} agents contains {a!r}; allowed: integers >= 1")
        numeric = self.numeric_fields()
        for name, bounds in self.randomize.items():
            if name not in numeric:
                raise ScenarioError(
                    f"{label} randomize field '{name}' is not a numeric parameter"
                    f"{did_you_mean(name, numeric)}; allowed: {', '.join(numeric)}"
                )
            low, high = bounds
            if not (math.isfinite(low) and math.isfinite(high)) or high < low:
                raise ScenarioError(
                    f"{label} randomize {name} = ({low}, {high}) must be finite with low <= high"
                )
            # the whole range must satisfy the class's own constraints
            for value in (low, high):
                dataclasses.replace(self, **{name: value, "randomize": {}})

    def is_random(self) -> bool:
        """Whether :meth:`draw` must be redrawn per episode (from the env's generator)."""
        return bool(self.randomize)

    @classmethod
    def numeric_fields(cls) -> list[str]:
        return [
            f.name
            for f in dataclasses.fields(cls)
            if f.name not in ("agents", "randomize") and f.type in ("float", float)
        ]

    def applies_to(self, n_agents: int) -> tuple[int, ...]:
        for a in self.agents:
            if a > n_agents:
                raise ScenarioError(
                    f"{self.kind} agents contains {a}; allowed: 1..{n_agents} (n_agents = {n_agents})"
                )
        return self.agents or tuple(range(1, n_agents + 1))

    def draw(self, n_env: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Parameter values for one follower, each shaped ``(E,)``."""
        values = {}
        for name in self.numeric_fields():
            if name in self.randomize:
                low, high = self.randomize[name]
                values[name] = rng.uniform(low, high, size=n_env)
            else:
                values[name] = np.full(n_env, float(getattr(self, name)))
        return values

    def rows(self, values: dict[str, np.ndarray], agent: int) -> np.ndarray:
        """Generic coefficient rows ``(E, len(generic))`` for follower ``agent``."""
        raise NotImplementedError


def compile_terms(
    items: tuple[WindowedComponent, ...],
    width: int,
    n_env: int,
    n_agents: int,
    rng: np.random.Generator | None,
    neutral: np.ndarray,
) -> np.ndarray:
    """Stack the rows of ``items`` into ``(E, N, K, width)``; unused slots get ``neutral``.

    Random draws happen in a fixed order (item, then follower), so a seed fixes them all.
    """
    per_agent: list[list[np.ndarray]] = [[] for _ in range(n_agents)]
    for item in items:
        for a in item.applies_to(n_agents):
            if item.is_random() and rng is None:
                raise ValueError("a randomised component needs a generator")
            values = item.draw(n_env, rng)  # type: ignore[arg-type]
            per_agent[a - 1].append(item.rows(values, a))
    k = max(1, max(len(rows) for rows in per_agent))
    out = np.broadcast_to(neutral, (n_env, n_agents, k, width)).copy()
    for i, rows in enumerate(per_agent):
        for q, row in enumerate(rows):
            out[:, i, q] = row
    return out
