"""mas-envs as a BenchMARL task family: the presets as tasks, over the native TorchRL env.

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from mas_envs.integrations.benchmarl import MasEnvsTask

    task = MasEnvsTask.RANDOMIZED.get_task()          # defaults; or get_task(config={...})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), seed=0,
               config=ExperimentConfig.get_from_yaml()).run()

Every preset of :func:`mas_envs.list_scenarios` is a member (``paper-fault-attack`` ->
``MasEnvsTask.PAPER_FAULT_ATTACK``). A task builds :func:`mas_envs.torchrl_env` with
``num_envs`` batched envs (one core, no ``SerialEnv``): group ``"followers"``, continuous
actions, a ``state`` entry (BenchMARL's centralised critics — MAPPO, MASAC — read it),
episodes of ``max_steps = ceil(max_steps_of_scenario / decision_interval)`` steps.

Task config (:class:`TaskConfig`, the ``config`` dict): ``decision_interval`` (control steps per
decision, default 10), ``action_limit`` (default 1.0), ``overrides`` (scenario fields,
``make_scenario(preset, **overrides)``, default none). BenchMARL reads task configs of its own
families from YAML files inside its package; :meth:`MasEnvsTask.get_from_yaml` reads
``path`` if given and otherwise returns the defaults.

Needs the ``clients`` extra and BenchMARL (``pip install --no-deps benchmarl``; README).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from mas_envs.integrations.torchrl_env import GROUP, LeaderFollowerTorchRLEnv
from mas_envs.presets import make_scenario


@dataclass
class TaskConfig:
    """The config of a mas-envs task (BenchMARL type-checks task configs with a dataclass)."""

    decision_interval: int = 10
    action_limit: float = 1.0
    overrides: dict = field(default_factory=dict)


def preset_of(task_name: str) -> str:
    """``"PAPER_FAULT_ATTACK"`` -> ``"paper-fault-attack"``."""
    return task_name.lower().replace("_", "-")


class MasEnvsClass(TaskClass):
    """How a mas-envs preset becomes a batched TorchRL env for BenchMARL."""

    def _config(self) -> dict[str, Any]:
        return asdict(TaskConfig(**copy.deepcopy(self.config)))

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("mas-envs tasks have continuous actions only")
        cfg = self._config()
        preset = preset_of(self.name)

        def make() -> EnvBase:
            return LeaderFollowerTorchRLEnv(
                preset, n_envs=num_envs, decision_interval=cfg["decision_interval"],
                action_limit=cfg["action_limit"], device=device, seed=seed, **cfg["overrides"],
            )  # fmt: skip

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        cfg = self._config()
        scenario = make_scenario(preset_of(self.name), **cfg["overrides"])
        return math.ceil(scenario.max_steps / cfg["decision_interval"])

    def has_render(self, env: EnvBase) -> bool:
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return dict(env.group_map)

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "mas_envs"

    @staticmethod
    def log_info(batch) -> dict[str, float]:
        return {}


class MasEnvsTask(Task):
    """The mas-envs presets as BenchMARL tasks (one member per :func:`list_scenarios` entry)."""

    PAPER_NOMINAL = None
    PAPER_FAULT_ATTACK = None
    SEVERE_FAULT = None
    REVERSED_DIRECTION = None
    DIRECTION_SWITCH = None
    DOS = None
    RANDOMIZED = None
    RANDOMIZED_DIRECTION = None
    RANDOMIZED_GRAPH = None

    @staticmethod
    def associated_class():
        return MasEnvsClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with the config in ``path`` (a YAML file of :class:`TaskConfig` fields), or
        with the defaults (BenchMARL looks for its own families' YAML inside its package)."""
        config: dict[str, Any] = {}
        if path is not None:
            import yaml

            with open(path) as f:
                config = yaml.safe_load(f) or {}
        return self.get_task(config=asdict(TaskConfig(**config)))


__all__ = ["GROUP", "MasEnvsClass", "MasEnvsTask", "TaskConfig", "preset_of"]
