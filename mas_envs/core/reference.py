"""Leader reference signals y_r(t) with analytic derivatives (docs/model.md §1).

Paper: ``y_r(t) = 0.5·cos(0.5 t)``. Each reference returns ``(E, order + 1)`` =
``(y_r, ẏ_r, ..., y_r^(order))`` so a controller of any system order m has what it needs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from mas_envs.config.validation import ScenarioError, check_choice, check_finite, check_range
from mas_envs.core.jit import JIT

REFERENCE_KINDS = ("cosine", "sines", "step", "constant")


@dataclass(frozen=True)
class ReferenceConfig:
    """``kind``:

    * ``cosine``: ``offset + amplitude·cos(freq·t + phase)`` (paper: 0.5, 0.5, 0, 0);
    * ``sines``: ``offset + Σ_q amplitudes[q]·sin(freqs[q]·t + phases[q])``;
    * ``step``: ``offset`` before ``step_time``, ``offset + amplitude`` after (derivatives 0);
    * ``constant``: ``offset``.
    """

    kind: str = "cosine"
    amplitude: float = 0.5
    freq: float = 0.5
    phase: float = 0.0
    offset: float = 0.0
    amplitudes: tuple[float, ...] = (0.5, 0.2)
    freqs: tuple[float, ...] = (0.5, 1.3)
    phases: tuple[float, ...] = (0.0, 0.0)
    step_time: float = 1.0

    def __post_init__(self) -> None:
        check_choice("reference kind", self.kind, REFERENCE_KINDS)
        for name in ("amplitude", "freq", "phase", "offset"):
            check_finite(f"reference {name}", getattr(self, name))
        check_range("reference step_time", self.step_time, 0.0)
        if not (len(self.amplitudes) == len(self.freqs) == len(self.phases)):
            raise ScenarioError(
                "reference amplitudes, freqs and phases must have the same length, got "
                f"{len(self.amplitudes)}, {len(self.freqs)}, {len(self.phases)}"
            )

    @functools.cached_property
    def _packed(self) -> tuple:
        sines = np.array([self.amplitudes, self.freqs, self.phases], float).reshape(3, -1)
        if self.kind == "cosine":  # one term: amplitude·cos(wt + p) = amplitude·sin(wt + p + π/2)
            sines = np.array([[self.amplitude], [self.freq], [self.phase + math.pi / 2]])
        elif self.kind != "sines":
            sines = np.zeros((3, 0))
        step = self.amplitude if self.kind == "step" else 0.0
        return sines, step, self.step_time, self.offset

    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        """``(len(t), order + 1)``: y_r and its first ``order`` derivatives at ``t``
        (``d^n/dt^n sin(wt + p) = w^n sin(wt + p + nπ/2)``)."""
        t = np.ascontiguousarray(t, dtype=float)
        sines, step, step_time, offset = self._packed
        out = np.empty(t.shape + (order + 1,))
        _reference_kernel(t.reshape(-1), sines, step, step_time, offset, out.reshape(-1, order + 1))
        return out


@nb.njit(**JIT)
def _reference_kernel(t, sines, step, step_time, offset, out):
    order = out.shape[1] - 1
    for e in range(t.shape[0]):
        for n in range(order + 1):
            v = 0.0
            for q in range(sines.shape[1]):
                a, w, p = sines[0, q], sines[1, q], sines[2, q]
                v += a * w**n * math.sin(w * t[e] + p + n * math.pi / 2)
            out[e, n] = v
        out[e, 0] += offset + (step if t[e] >= step_time else 0.0)
