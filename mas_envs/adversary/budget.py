"""The attacker's budget: what the adversary env lets an attacker do, whatever its actions.

An attacker's action ``a_i ∈ [-1, 1]³`` (clipped) drives the external channels of follower i
(:data:`mas_envs.core.families.EXTERNAL`): the sensor deception ``Γ_i = a_i1·Γ̄``, the
control-channel injection ``Ω_i = a_i2·Ω̄`` and the jam of its incoming links while
``a_i3 > 0``, at most ``duty`` of the episode's control steps (counted per follower; once
spent, the jam is off for the rest of the episode). With a ``rate`` bound, Γ_i and Ω_i move
by at most ``rate·Γ̄`` and ``rate·Ω̄`` per second (full scale in ``1/rate`` s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mas_envs.config.validation import ConfigError, did_you_mean


class BudgetError(ConfigError, ValueError):
    """An unknown budget name or an amplitude, duty or rate out of range."""


@dataclass(frozen=True)
class AttackBudget:
    """Bounds of an attacker: ``sensor`` Γ̄ (dimensionless, ≥ 0), ``injection`` Ω̄ (units of
    u, ≥ 0), ``duty`` the largest share of an episode's control steps a follower may be
    jammed (in [0, 1]), ``rate`` None or the largest change of Γ_i, Ω_i per second in units of
    their bound (> 0, 1/s)."""

    name: str = "custom"
    sensor: float = 0.1
    injection: float = 0.0
    duty: float = 0.0
    rate: float | None = None

    def __post_init__(self) -> None:
        for field in ("sensor", "injection", "duty"):
            v = getattr(self, field)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BudgetError(
                    f"budget {field} = {v!r} is not allowed; allowed: a finite number"
                )
            if v < 0:
                raise BudgetError(f"budget {field} = {v!r} is negative; allowed: >= 0")
        if self.duty > 1:
            raise BudgetError(f"budget duty = {self.duty!r} is not allowed; allowed: [0, 1]")
        if self.rate is not None and not (isinstance(self.rate, (int, float))
                                          and math.isfinite(self.rate) and self.rate > 0):  # fmt: skip
            raise BudgetError(f"budget rate = {self.rate!r} is not allowed; allowed: None or > 0")

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels this budget lets the attacker hold (and so takes from the scenario):
        the sensor always, the injection when Ω̄ > 0, the jam when the duty is > 0."""
        return (
            ("sensor",)
            + (("injection",) if self.injection > 0 else ())
            + (("jam",) if self.duty > 0 else ())
        )

    def to_dict(self) -> dict:
        return {"name": self.name, "sensor": self.sensor, "injection": self.injection,
                "duty": self.duty, "rate": self.rate}  # fmt: skip


#: the named budgets (Γ̄ = 0.1 is the paper's deception amplitude)
BUDGETS: dict[str, AttackBudget] = {
    "paper": AttackBudget("paper", sensor=0.1),
    "injection": AttackBudget("injection", sensor=0.1, injection=2.0),
    "full": AttackBudget("full", sensor=0.1, injection=2.0, duty=0.2),
}


def make_budget(budget: str | AttackBudget | dict) -> AttackBudget:
    """A budget from its name, an :class:`AttackBudget` or a dict of its fields."""
    if isinstance(budget, AttackBudget):
        return budget
    if isinstance(budget, dict):
        try:
            return AttackBudget(**budget)
        except TypeError as exc:
            raise BudgetError(f"budget {budget!r}: {exc}") from None
    if isinstance(budget, str) and budget in BUDGETS:
        return BUDGETS[budget]
    raise BudgetError(f"unknown budget {budget!r}{did_you_mean(str(budget), list(BUDGETS))}; "
                      f"allowed: {', '.join(BUDGETS)} or an AttackBudget")  # fmt: skip
