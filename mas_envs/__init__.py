"""mas-envs: leader-follower multi-agent tracking under actuator faults and cyber attacks.

* :func:`parallel_env` — the PettingZoo ParallelEnv (one agent per follower);
* ``gymnasium.make("mas_envs/LeaderFollower-v0", scenario=...)`` — the centralised view;
* :class:`BatchedCore` — the batched simulation both are built on;
* :func:`make_scenario`, :func:`list_scenarios`, :class:`Scenario` — configuration.
"""

from __future__ import annotations

from mas_envs.batched import BatchedCore, StepResult
from mas_envs.config.validation import ConfigError, ScenarioError, ScenarioTypeError
from mas_envs.envs.gym_view import LeaderFollowerEnv
from mas_envs.envs.parallel import LeaderFollowerParallelEnv, parallel_env
from mas_envs.presets import list_scenarios, make_scenario
from mas_envs.scenario import Scenario

__version__ = "0.1.0"
GYM_ID = "mas_envs/LeaderFollower-v0"


def register_envs() -> None:
    """Register the Gymnasium id (idempotent; done on import)."""
    import gymnasium

    if GYM_ID not in gymnasium.registry:
        gymnasium.register(id=GYM_ID, entry_point="mas_envs.envs.gym_view:LeaderFollowerEnv")


register_envs()

__all__ = [
    "BatchedCore",
    "GYM_ID",
    "LeaderFollowerEnv",
    "LeaderFollowerParallelEnv",
    "Scenario",
    "ConfigError",
    "ScenarioError",
    "ScenarioTypeError",
    "StepResult",
    "list_scenarios",
    "make_scenario",
    "parallel_env",
    "register_envs",
]
