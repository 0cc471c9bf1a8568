"""mas-envs: leader-follower multi-agent tracking under actuator faults and cyber attacks.

* :func:`parallel_env` — the PettingZoo ParallelEnv (one agent per follower);
* ``gymnasium.make("mas_envs/LeaderFollower-v0", scenario=...)`` — the centralised view;
  ``gymnasium.make_vec(..., num_envs=E, vectorization_mode="vector_entry_point")`` — E of
  them over one batched core (:mod:`mas_envs.envs.vector`);
* :func:`torchrl_env` — a TorchRL ``EnvBase`` over the batched core (``clients`` extra);
* :class:`BatchedCore` — the batched simulation both are built on;
* :func:`adversary_env`, :func:`game_env` — attackers as agents against a defender, or
  followers and attackers in one game (:mod:`mas_envs.adversary`);
* :func:`make_scenario`, :func:`list_scenarios`, :class:`Scenario` — configuration.
"""

from __future__ import annotations

from mas_envs.adversary import AttackBudget, adversary_env, game_env
from mas_envs.batched import BatchedCore, StepResult
from mas_envs.config.validation import ConfigError, ScenarioError, ScenarioTypeError
from mas_envs.envs.gym_view import LeaderFollowerEnv
from mas_envs.envs.parallel import LeaderFollowerParallelEnv, parallel_env
from mas_envs.presets import list_scenarios, make_scenario
from mas_envs.scenario import Scenario

__version__ = "0.2.0"
GYM_ID = "mas_envs/LeaderFollower-v0"


def register_envs() -> None:
    """Register the Gymnasium id (idempotent; done on import)."""
    import gymnasium

    if GYM_ID not in gymnasium.registry:
        gymnasium.register(
            id=GYM_ID,
            entry_point="mas_envs.envs.gym_view:LeaderFollowerEnv",
            vector_entry_point="mas_envs.envs.vector:make_vector_env",
        )


def torchrl_env(scenario="paper-fault-attack", n_envs=1, decision_interval=1, device="cpu", **kw):
    """A TorchRL ``EnvBase`` over the batched core, batch ``(n_envs,)``, group ``"followers"``
    (:mod:`mas_envs.integrations.torchrl_env`; needs the ``clients`` extra, imported on first call)."""
    from mas_envs.integrations.torchrl_env import torchrl_env as make

    return make(scenario, n_envs=n_envs, decision_interval=decision_interval, device=device, **kw)


register_envs()

__all__ = [
    "AttackBudget",
    "BatchedCore",
    "GYM_ID",
    "LeaderFollowerEnv",
    "LeaderFollowerParallelEnv",
    "Scenario",
    "ConfigError",
    "ScenarioError",
    "ScenarioTypeError",
    "StepResult",
    "adversary_env",
    "game_env",
    "list_scenarios",
    "make_scenario",
    "parallel_env",
    "register_envs",
    "torchrl_env",
]
