"""The fault and attack families as data (docs/model.md §3–4): each declared once, here, with
its name, its parameter row's fields, their neutral values, its formula and equation, and —
for the families a caller may drive step by step — the row of its external channel.

A component of a scenario (a gain fault, a sensor deception, …) compiles to rows of its
family's fields (``WindowedComponent.rows``); the kernels read a row by field name through
the index constants of :mod:`mas_envs.core.terms`, derived from :attr:`Family.fields`; the
neutral row (the family's identity: ρ·1, ζ + 0, Γ = 0, d·1, Ω + 0) pads a follower that has
fewer components than another and marks slots the kernels may skip. The order of
:data:`FAMILIES` is the order the core stores and the kernels receive them.

**External channels.** :data:`EXTERNAL` names the channels an attacker (or any caller) sets
per control step instead of a scripted waveform: the sensor deception Γ_i and the
control-channel injection Ω_i are one extra row of their family per follower, whose driven
field the caller writes (the other fields make the family's formula return that value
exactly: Γ = offset with no sine term, Ω = amp·sin(π/2) = amp); the jam blocks every
incoming link of a follower (the leader link in ``global`` mode) in the network
(:mod:`mas_envs.core.network`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Family:
    """One fault or attack family: its row layout (``neutral``'s keys, in order), the neutral
    values, and the formula the kernels evaluate (for the docs and error messages)."""

    name: str
    title: str
    equation: str
    formula: str
    neutral: dict[str, float] = field(default_factory=dict)

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(self.neutral)

    @property
    def width(self) -> int:
        return len(self.neutral)

    def index(self, name: str) -> int:
        """The column of field ``name`` in this family's rows."""
        try:
            return self.fields.index(name)
        except ValueError:
            raise KeyError(f"family {self.name!r} has no field {name!r} "
                           f"(fields: {', '.join(self.fields)})") from None  # fmt: skip

    def neutral_row(self) -> np.ndarray:
        return np.array(list(self.neutral.values()), dtype=float)

    def row(self, **values: float) -> np.ndarray:
        """The neutral row with ``values`` set (by field name)."""
        out = self.neutral_row()
        for name, v in values.items():
            out[self.index(name)] = v
        return out


INF = math.inf

GAIN = Family(
    "gain", "actuator gain fault ρ_i", "eq. 2.4",
    "ρ = Π max(floor, base + rate·(t − onset) + amp·sin(state_coef·x_i1 + freq·t + phase)) "
    "over the components inside their windows",
    {"base": 1.0, "amp": 0.0, "state_coef": 0.0, "freq": 0.0, "phase": 0.0, "rate": 0.0,
     "floor": 0.0, "onset": 0.0, "end": INF},
)  # fmt: skip
BIAS = Family(
    "bias", "actuator bias fault ζ_i", "eq. 2.4",
    "ζ = Σ (offset + amp·cos(freq·t + phase)) over the components inside their windows",
    {"offset": 0.0, "amp": 0.0, "freq": 0.0, "phase": 0.0, "onset": 0.0, "end": INF},
)  # fmt: skip
SENSOR = Family(
    "sensor", "sensor deception Γ_i, a_i", "eq. 2.2",
    "x̄_ik = (1 + Γ_i)·x_ik + a_ik; a row adds offset + amp·sin(w1·t + phase)·cos(w2·t) to Γ "
    "(additive = 0) or to a (additive = 1) on the states of its state_mask (−1: every state)",
    {"additive": 0.0, "amp": 0.0, "w1": 0.0, "phase": 0.0, "w2": 0.0, "offset": 0.0,
     "state_mask": 0.0, "onset": 0.0, "end": INF},
)  # fmt: skip
CHANNEL_GAIN = Family(
    "chgain", "control-channel gain d_i", "eq. 2.3",
    "d = Π (inside if the component's window holds t else outside)",
    {"outside": 1.0, "inside": 1.0, "onset": 0.0, "end": INF},
)  # fmt: skip
INJECTION = Family(
    "inj", "control-channel injection Ω_i", "eq. 2.3",
    "Ω = Σ amp·sin(freq·t + state_coef·x_i1 + phase) over the components inside their windows",
    {"amp": 0.0, "freq": 0.0, "state_coef": 0.0, "phase": 0.0, "onset": 0.0, "end": INF},
)  # fmt: skip

#: every family, in the core's and the kernels' order
FAMILIES: dict[str, Family] = {f.name: f for f in (GAIN, BIAS, SENSOR, CHANNEL_GAIN, INJECTION)}


@dataclass(frozen=True)
class Channel:
    """An externally driven channel: the family whose extra row it writes (``None`` for the
    jam, which acts on the network), the driven field and the rest of that row."""

    name: str
    description: str
    family: str | None = None
    driven: str | None = None
    template: dict[str, float] = field(default_factory=dict)

    def row(self) -> np.ndarray:
        """The channel's row with the driven value 0."""
        return FAMILIES[self.family].row(**self.template)


#: the channels a caller can drive per control step (:meth:`BatchedCore.set_external`)
EXTERNAL: dict[str, Channel] = {
    c.name: c
    for c in (
        Channel("sensor", "Γ_i: x̄_i = (1 + Γ_i)·x_i on every state, at the measurement that "
                "ends the step", "sensor", "offset", {"state_mask": -1.0}),
        Channel("injection", "Ω_i: added to the command inside the actuator, ũ_i = d_i·u_i + "
                "Ω_i, over the step", "inj", "amp", {"phase": math.pi / 2}),
        Channel("jam", "> 0: follower i receives nothing on its incoming links at the end of "
                "the step (the leader link in global mode) and holds the last values"),
    )
}  # fmt: skip
