"""The attacker as agents: an adversary game in which ``N`` attackers drive the external
channels (sensor deception Γ_i, control-channel injection Ω_i, jam of a follower's links)
within a budget, against a defender (:mod:`mas_envs.adversary.core`), as a PettingZoo
ParallelEnv of attackers or of followers and attackers together
(:mod:`mas_envs.adversary.parallel`); the SB3 VecEnv for training attackers at core speed
is :mod:`mas_envs.integrations.adversary_vec_env`."""

from __future__ import annotations

from typing import Any

from mas_envs.adversary.budget import BUDGETS, AttackBudget, BudgetError, make_budget
from mas_envs.adversary.core import OBJECTIVES, AdversaryCore, attacker_layout
from mas_envs.adversary.parallel import AdversaryParallelEnv, GameParallelEnv


def adversary_env(scenario: Any = "paper-fault-attack", defender: Any = "adaptive-fuzzy",
                  budget: Any = "paper", decision_interval: int = 10, objective: str = "reward",
                  **overrides: Any) -> AdversaryParallelEnv:  # fmt: skip
    """The attackers ``attacker_1 … attacker_N`` of ``scenario`` against ``defender`` (a
    controller name, a run directory, ``package.module:function`` or a policy object) within
    ``budget`` (``paper``, ``injection``, ``full`` or an :class:`AttackBudget`), paid the
    negative of the defenders' team reward (``objective="tracking"``: of its tracking part)."""
    return AdversaryParallelEnv(scenario, defender, budget, decision_interval, objective,
                                **overrides)  # fmt: skip


def game_env(scenario: Any = "paper-fault-attack", budget: Any = "paper",
             decision_interval: int = 10, **overrides: Any) -> GameParallelEnv:  # fmt: skip
    """Followers and attackers as agents of one ParallelEnv (self-play, MARL on the game)."""
    return GameParallelEnv(scenario, budget, decision_interval, **overrides)


__all__ = ["OBJECTIVES", "AdversaryCore", "AdversaryParallelEnv", "AttackBudget", "BUDGETS", "BudgetError",
           "GameParallelEnv", "adversary_env", "attacker_layout", "game_env", "make_budget"]  # fmt: skip
