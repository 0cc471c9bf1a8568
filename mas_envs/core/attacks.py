"""Cyber attacks (docs/model.md §4): sensor deception, control-channel deception, DoS.

* Sensor / communication deception (eq. 2.2): ``x̄_ik = (1 + Γ_i(t))·x_ik + a_ik(t)`` with
  multiplicative terms ``Γ = amp·sin(w1 t + phase)·cos(w2 t)`` (paper: 0.1 sin(t) cos(2t) on
  10–18 s) and additive false-data injection ``a = offset + amp·sin(w1 t + phase)``.
* Control-channel deception (eq. 2.3): ``ũ_i = d_i(t)·u_i + Ω_i(x_i, t)`` with ``d`` a
  product of piecewise-constant gains (``d < 0`` reverses the control direction) and
  ``Ω = amp·sin(freq·t + state_coef·x_i1 + phase)``, bounded by ``|amp|``.
* DoS on links (:mod:`mas_envs.core.dos`): during attack intervals a follower receives
  nothing on the attacked links and holds the last value it received
  (:mod:`mas_envs.core.network`).

Each attack is a frozen dataclass with its eq. and its parameter row; the kernels that evaluate
the rows are :mod:`mas_envs.core.sensor_signals` (sensor deception) and
:mod:`mas_envs.core.kernel` (control channel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mas_envs.config.validation import ScenarioError, check_finite, check_range, register
from mas_envs.core.dos import DoSAttack
from mas_envs.core.families import FAMILIES
from mas_envs.core.windowed import WindowedComponent

# the families' row layouts and neutral rows (declared once: mas_envs.core.families)
SENSOR_GENERIC = FAMILIES["sensor"].fields
CHANNEL_GAIN_GENERIC = FAMILIES["chgain"].fields
INJECTION_GENERIC = FAMILIES["inj"].fields
SENSOR_NEUTRAL = FAMILIES["sensor"].neutral_row()
CHANNEL_GAIN_NEUTRAL = FAMILIES["chgain"].neutral_row()
INJECTION_NEUTRAL = FAMILIES["inj"].neutral_row()


def _mask(states: tuple[int, ...]) -> float:
    return float(sum(1 << (k - 1) for k in states)) if states else -1.0  # -1: every state


class SensorAttack(WindowedComponent):
    """Base of the deception attacks on measured / transmitted states."""

    generic: ClassVar[tuple[str, ...]] = SENSOR_GENERIC


class ChannelAttack(WindowedComponent):
    """Base of the deception attacks on the control channel."""


def _check_states(kind: str, states: tuple[int, ...]) -> None:
    for k in states:
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 30:
            raise ScenarioError(f"{kind} states contains {k!r}; allowed: state indices 1..m")


@register(SensorAttack, "multiplicative")
@dataclass(frozen=True)
class MultiplicativeDeception(SensorAttack):
    """Γ_i(t) = amplitude·sin(w1·t + phase)·cos(w2·t) (eq. 2.2; paper: 0.1, 1, 0, 2)."""

    amplitude: float = 0.1
    w1: float = 1.0
    phase: float = 0.0
    w2: float = 2.0
    states: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("amplitude", "w1", "phase", "w2"):
            check_finite(f"multiplicative {name}", getattr(self, name))
        _check_states(self.kind, self.states)

    def rows(self, v, agent):
        n = len(v["onset"])
        z = np.zeros(n)
        mask = np.full(n, _mask(self.states))
        cols = [z, v["amplitude"], v["w1"], v["phase"], v["w2"], z, mask, v["onset"], v["end"]]
        return np.stack(cols, axis=1)


@register(SensorAttack, "additive")
@dataclass(frozen=True)
class AdditiveInjection(SensorAttack):
    """False-data injection a_i(t) = offset + amplitude·sin(freq·t + phase)."""

    offset: float = 0.1
    amplitude: float = 0.0
    freq: float = 1.0
    phase: float = 0.0
    states: tuple[int, ...] = (1,)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("offset", "amplitude", "freq", "phase"):
            check_finite(f"additive {name}", getattr(self, name))
        _check_states(self.kind, self.states)

    def rows(self, v, agent):
        n = len(v["onset"])
        z, one = np.zeros(n), np.ones(n)
        mask = np.full(n, _mask(self.states))
        cols = [
            one,
            v["amplitude"],
            v["freq"],
            v["phase"],
            z,
            v["offset"],
            mask,
            v["onset"],
            v["end"],
        ]
        return np.stack(cols, axis=1)


@register(ChannelAttack, "gain")
@dataclass(frozen=True)
class ChannelGain(ChannelAttack):
    """d_i = gain inside the window, 1 outside (gain = -1: reversed control direction)."""

    generic: ClassVar[tuple[str, ...]] = CHANNEL_GAIN_GENERIC
    gain: float = -1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_finite("channel gain", self.gain)
        if self.gain == 0:
            raise ScenarioError("channel gain = 0 is not allowed: use a 'stuck' gain fault")

    def rows(self, v, agent):
        return np.stack([np.ones_like(v["gain"]), v["gain"], v["onset"], v["end"]], axis=1)


@register(ChannelAttack, "sign-switch")
@dataclass(frozen=True)
class SignSwitch(ChannelAttack):
    """d_i switches from ``before`` to ``after`` at ``onset`` (outside the paper's theory)."""

    generic: ClassVar[tuple[str, ...]] = CHANNEL_GAIN_GENERIC
    onset: float = 10.0
    before: float = 1.0
    after: float = -1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("before", "after"):
            check_finite(f"sign-switch {name}", getattr(self, name))
            if getattr(self, name) == 0:
                raise ScenarioError(f"sign-switch {name} = 0 is not allowed; it must be nonzero")

    def rows(self, v, agent):
        return np.stack([v["before"], v["after"], v["onset"], v["end"]], axis=1)


@register(ChannelAttack, "random-direction")
@dataclass(frozen=True)
class RandomDirection(ChannelAttack):
    """Unknown and switching control direction, drawn per episode and follower (for training
    direction-aware policies): d_i starts at -1 with probability ``reversed_probability``
    (else +1) and, with probability ``switch_probability``, flips sign once at a time drawn
    uniformly in ``[onset, latest]``."""

    generic: ClassVar[tuple[str, ...]] = CHANNEL_GAIN_GENERIC
    reversed_probability: float = 0.5
    switch_probability: float = 0.5
    onset: float = 5.0
    latest: float = 15.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("reversed_probability", "switch_probability"):
            check_range(f"random-direction {name}", getattr(self, name), 0.0, 1.0)
        check_range("random-direction latest", self.latest, self.onset)
        # the inherited window fields that would otherwise be ignored: refuse them
        if self.end != math.inf:
            raise ScenarioError(
                f"random-direction end = {self.end} is not allowed: the drawn direction holds to the "
                "end of the episode (the switch time is drawn in [onset, latest])"
            )
        if self.randomize:
            raise ScenarioError(
                f"random-direction randomize {sorted(self.randomize)} is not allowed: it draws its "
                "own parameters every episode (reversed_probability, switch_probability, "
                "[onset, latest])"
            )

    def is_random(self) -> bool:
        return True

    def draw(self, n_env: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        start = np.where(rng.random(n_env) < self.reversed_probability, -1.0, 1.0)
        flip = rng.random(n_env) < self.switch_probability
        when = rng.uniform(self.onset, self.latest, size=n_env)
        return {"before": start, "after": np.where(flip, -start, start), "when": when}

    def rows(self, v, agent):
        return np.stack([v["before"], v["after"], v["when"], np.full_like(v["when"], np.inf)], 1)


@register(ChannelAttack, "injection")
@dataclass(frozen=True)
class BoundedInjection(ChannelAttack):
    """Ω_i(x_i, t) = amplitude·sin(freq·t + state_coef·x_i1 + phase), |Ω| <= |amplitude|."""

    generic: ClassVar[tuple[str, ...]] = INJECTION_GENERIC
    amplitude: float = 0.5
    freq: float = 1.0
    state_coef: float = 1.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("amplitude", "freq", "state_coef", "phase"):
            check_finite(f"injection {name}", getattr(self, name))

    def rows(self, v, agent):
        cols = [v["amplitude"], v["freq"], v["state_coef"], v["phase"], v["onset"], v["end"]]
        return np.stack(cols, axis=1)


@dataclass(frozen=True)
class AttackConfig:
    """The attacks of a scenario."""

    sensor: tuple[SensorAttack, ...] = ()
    channel: tuple[ChannelAttack, ...] = ()
    dos: DoSAttack | None = None
