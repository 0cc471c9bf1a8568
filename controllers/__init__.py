"""Analytic baseline controllers as policies (docs/model.md §6).

``controllers.make(name, env, **gains)`` builds one for a mas_envs ParallelEnv, Gymnasium
env or BatchedCore; ``controllers.list_controllers()`` lists the names.
"""

from __future__ import annotations

from typing import Any

from controllers.adaptive_fuzzy import (
    AdaptiveFuzzyController,
    AdaptiveFuzzyGains,
    ConventionalController,
    NussbaumAdaptiveFuzzyController,
)
from controllers.base import Policy, make_from_env
from controllers.nussbaum import NussbaumFunction, get_nussbaum
from controllers.reference_predictor import PredictiveAdaptiveFuzzyController
from controllers.simple import PDController, ZeroController
from controllers.smc_paper import SMCPaperController
from mas_envs.config.validation import did_you_mean

CONTROLLERS: dict[str, type[Policy]] = {
    "adaptive-fuzzy": AdaptiveFuzzyController,
    "adaptive-fuzzy-nussbaum": NussbaumAdaptiveFuzzyController,
    "smc-paper": SMCPaperController,
    "conventional": ConventionalController,
    "pd": PDController,
    "adaptive-fuzzy-predictive": PredictiveAdaptiveFuzzyController,
    "zero": ZeroController,
}


def list_controllers() -> list[str]:
    """Names accepted by :func:`make`."""
    return list(CONTROLLERS)


def default_nussbaum(name: str) -> NussbaumFunction | None:
    """The Nussbaum function controller ``name`` uses with its default gains (None: it assumes
    a known control direction), without building it."""
    kind = getattr(CONTROLLERS[name], "DEFAULTS", {}).get("nussbaum")
    return None if kind is None else get_nussbaum(kind)


def make(
    name: str, env: Any, n_envs: int | None = None, decision_interval: int = 1, **gains: Any
) -> Policy:
    """Controller ``name`` for ``env`` with ``gains`` overriding its defaults; with
    ``decision_interval`` k it is asked every k control steps (see :class:`Policy`)."""
    if name not in CONTROLLERS:
        raise ValueError(
            f"unknown controller {name!r}{did_you_mean(str(name), list(CONTROLLERS))}; "
            f"allowed: {', '.join(CONTROLLERS)}"
        )
    return make_from_env(
        CONTROLLERS[name], env, n_envs=n_envs, decision_interval=decision_interval, **gains
    )


__all__ = [
    "AdaptiveFuzzyController",
    "AdaptiveFuzzyGains",
    "CONTROLLERS",
    "ConventionalController",
    "NussbaumAdaptiveFuzzyController",
    "PDController",
    "PredictiveAdaptiveFuzzyController",
    "Policy",
    "SMCPaperController",
    "ZeroController",
    "list_controllers",
    "make",
]
