"""TD3 with an action penalty in its actor's objective (docs/offpolicy.md, "Plain SAC and TD3").

SB3's TD3 trains its actor on ``-critic.q1_forward(s, π(s)).mean()``. Here the critic's
``q1_forward`` returns ``Q₁/mean|Q₁| − λ·|a|²`` instead of ``Q₁``. The first term is Q scaled by
the batch's mean magnitude (held constant in the gradient), as in TD3+BC (Fujimoto & Gu 2021);
the second term penalises the size of the action, where TD3+BC has its behaviour-cloning term.
The critics' own training (``forward``) is unchanged.

Why: without it, TD3's deterministic actor puts 30–95 % of its actions at the bound within its
first 20 k decisions, and the plant settles at a far equilibrium, worse than zero control on
four of five seeds. With a penalty and no random warm-up (``learning_starts`` 0) no action is at
the bound and TD3 is better than zero control on every seed. The default λ = 1 gives SSE
0.58–0.99 on five seeds. λ = 0.3 tracks better on three of them (0.45–0.52), but the other two
start at a far equilibrium and are still leaving it at 800 k decisions (1.63 and 2.42). (Those
are 800 k-decision runs of plain ``td3``; ``td3-sliding`` adds the sliding term,
:mod:`training.sliding_actor`, and stops at 100 k.)
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.td3.policies import TD3Policy


class ActorObjectiveCritic(ContinuousCritic):
    """TD3's critics. ``q1_forward``, which TD3 uses only for its actor's loss, returns the
    penalised objective ``Q₁/mean|Q₁| − action_penalty·|a|²``."""

    def __init__(self, *args: Any, action_penalty: float = 0.0, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.action_penalty = float(action_penalty)

    def q1_forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        q = super().q1_forward(obs, actions)
        scale = q.abs().mean().detach().clamp(min=1e-6)
        return q / scale - self.action_penalty * actions.pow(2).sum(dim=1, keepdim=True)


class PenalisedTD3Policy(TD3Policy):
    """TD3's policy with :class:`ActorObjectiveCritic` critics (``action_penalty`` λ ≥ 0)."""

    def __init__(self, *args: Any, action_penalty: float = 0.0, **kwargs: Any):
        self.action_penalty = float(action_penalty)  # read by make_critic during __init__
        super().__init__(*args, **kwargs)

    def make_critic(self, features_extractor: Any = None) -> ActorObjectiveCritic:
        kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return ActorObjectiveCritic(**kwargs, action_penalty=self.action_penalty).to(self.device)
