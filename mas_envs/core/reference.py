"""Leader reference signals y_r(t) with analytic derivatives (MODEL.md §1).

Paper: ``y_r(t) = 0.5·cos(0.5 t)``. Each reference returns ``(E, order + 1)`` =
``(y_r, ẏ_r, ..., y_r^(order))`` so a controller of any system order m has what it needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mas_envs.config._data import check_choice, check_finite, check_range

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
            raise ValueError(
                "reference amplitudes, freqs and phases must have the same length, got "
                f"{len(self.amplitudes)}, {len(self.freqs)}, {len(self.phases)}"
            )

    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        """``(len(t), order + 1)``: y_r and its first ``order`` derivatives at ``t``."""
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape + (order + 1,))
        if self.kind == "cosine":
            for n in range(order + 1):
                # d^n/dt^n cos(wt + p) = w^n cos(wt + p + n·π/2)
                out[..., n] = (
                    self.amplitude
                    * self.freq**n
                    * np.cos(self.freq * t + self.phase + n * math.pi / 2)
                )
        elif self.kind == "sines":
            for a, w, p in zip(self.amplitudes, self.freqs, self.phases):
                for n in range(order + 1):
                    out[..., n] += a * w**n * np.sin(w * t + p + n * math.pi / 2)
        elif self.kind == "step":
            out[..., 0] = np.where(t >= self.step_time, self.amplitude, 0.0)
        out[..., 0] += self.offset
        return out
