"""Actuator faults (docs/model.md §3; paper eq. 2.4, 2.6): ``u^applied = ρ_i(x_i, t)·ũ_i + ζ_i(t)``.

Gain faults compose by product, bias faults by sum. Outside a fault's window ``[onset, end)``
its gain term is 1 and its bias term 0. Every gain family reduces to the generic row

    ρ_term = max(floor, base + amp·sin(state_coef·x_i1 + freq·t + phase) + rate·(t - onset))

(kernel: :mod:`mas_envs.core.kernel`), every bias family to
``ζ_term = offset + amp·cos(freq·t + phase)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mas_envs.config.validation import ScenarioError, check_finite, check_range, register
from mas_envs.core.families import FAMILIES
from mas_envs.core.windowed import WindowedComponent

# the families' row layouts (declared once: mas_envs.core.families)
GAIN_GENERIC = FAMILIES["gain"].fields
BIAS_GENERIC = FAMILIES["bias"].fields
#: row of a gain slot with no fault / a bias slot with no fault
GAIN_NEUTRAL = FAMILIES["gain"].neutral_row()
BIAS_NEUTRAL = FAMILIES["bias"].neutral_row()


class GainFault(WindowedComponent):
    """Base of the multiplicative actuator faults ρ_i(x, t)."""

    generic: ClassVar[tuple[str, ...]] = GAIN_GENERIC


class BiasFault(WindowedComponent):
    """Base of the additive actuator faults ζ_i(t)."""

    generic: ClassVar[tuple[str, ...]] = BIAS_GENERIC


def _gain_row(v, base, amp=0.0, state_coef=0.0, freq=0.0, phase=0.0, rate=0.0, floor=0.0):
    n = len(v["onset"])
    cols = [base, amp, state_coef, freq, phase, rate, floor, v["onset"], v["end"]]
    return np.stack([np.broadcast_to(np.asarray(c, float), (n,)) for c in cols], axis=1)


@register(GainFault, "loss")
@dataclass(frozen=True)
class LossOfEffectiveness(GainFault):
    """Constant loss of effectiveness ρ = value ∈ (0, 1]; with ``onset > 0`` an abrupt loss."""

    value: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("loss value", self.value, 0.0, 1.0, low_open=True)

    def rows(self, v, agent):
        return _gain_row(v, v["value"])


@register(GainFault, "sinusoidal")
@dataclass(frozen=True)
class SinusoidalGain(GainFault):
    """Paper's fault ρ_i = base + amplitude·sin(state_coef·x_i1 + ω_i t + phase), with
    ω_i = freq·i when ``freq_scales_with_agent`` (paper: 1 + 0.3 sin(x_i1 + i t), m_i = i)."""

    base: float = 1.0
    amplitude: float = 0.3
    state_coef: float = 1.0
    freq: float = 1.0
    phase: float = 0.0
    freq_scales_with_agent: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("state_coef", "freq", "phase"):
            check_finite(f"sinusoidal {name}", getattr(self, name))
        check_range("sinusoidal base", self.base, 0.0, low_open=True)
        if abs(self.amplitude) >= self.base:
            raise ScenarioError(
                f"sinusoidal amplitude = {self.amplitude} is not allowed: |amplitude| must be "
                f"< base = {self.base} so that ρ stays > 0 (use kind 'stuck' for ρ = 0)"
            )

    def rows(self, v, agent):
        freq = v["freq"] * (agent if self.freq_scales_with_agent else 1.0)
        return _gain_row(v, v["base"], v["amplitude"], v["state_coef"], freq, v["phase"])


@register(GainFault, "drift")
@dataclass(frozen=True)
class DriftingGain(GainFault):
    """Drifting gain ρ = max(floor, 1 + rate·(t - onset)) (slow actuator degradation)."""

    rate: float = -0.02
    floor: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        check_finite("drift rate", self.rate)
        check_range("drift floor", self.floor, 0.0, 1.0, low_open=True)

    def rows(self, v, agent):
        return _gain_row(v, 1.0, rate=v["rate"], floor=v["floor"])


@register(GainFault, "stuck")
@dataclass(frozen=True)
class StuckActuator(GainFault):
    """Zero effectiveness ρ = 0 (the case the paper excludes; controllers may fail)."""

    def rows(self, v, agent):
        return _gain_row(v, 0.0)


@register(BiasFault, "constant")
@dataclass(frozen=True)
class ConstantBias(BiasFault):
    """Constant bias ζ = value from ``onset`` (a bias step when ``onset > 0``)."""

    value: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        check_finite("constant bias value", self.value)

    def rows(self, v, agent):
        z = np.zeros_like(v["value"])
        return np.stack([v["value"], z, z, z, v["onset"], v["end"]], axis=1)


@register(BiasFault, "sinusoidal")
@dataclass(frozen=True)
class SinusoidalBias(BiasFault):
    """Paper's bias ζ = offset + amplitude·cos(freq·t + phase) (paper: 0.15 cos(1.5 t))."""

    amplitude: float = 0.15
    freq: float = 1.5
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("amplitude", "freq", "phase", "offset"):
            check_finite(f"sinusoidal bias {name}", getattr(self, name))

    def rows(self, v, agent):
        return np.stack(
            [v["offset"], v["amplitude"], v["freq"], v["phase"], v["onset"], v["end"]], axis=1
        )


@dataclass(frozen=True)
class FaultConfig:
    """The actuator faults of a scenario: lists of gain and bias faults."""

    gain: tuple[GainFault, ...] = ()
    bias: tuple[BiasFault, ...] = ()
