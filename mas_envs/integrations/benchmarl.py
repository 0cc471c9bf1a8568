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
decision, default 10), ``action_limit`` (default 1.0), ``normalize_obs`` (default True: the
task's env transforms are two ``ObservationNorm`` — ``(x − mean)/std`` of the followers'
observations and of the state, the statistics of one seeded episode of 32 envs under Gaussian
actions of std 0.14, fixed for the whole training, so an exported actor can fold them into its
first layer), ``overrides`` (scenario fields, ``make_scenario(preset).replace(**overrides)``,
default none). :func:`task_of` builds the task of a preset name or of a scenario file
``{base: PRESET, overrides: {...}}`` (``examples/scenarios/graph-general.yaml``: the
``randomized-graph`` task with the file's overrides). With these defaults BenchMARL's MAPPO
tracks on ``paper-fault-attack`` after training on ``randomized`` (``examples/benchmarl_mappo.py``,
which also sets the initial policy and the budget; docs/experiments.md). BenchMARL reads task
configs of its own families from YAML files inside its package;
:meth:`MasEnvsTask.get_from_yaml` reads ``path`` if given and otherwise returns the defaults.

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
from torchrl.envs import EnvBase, ObservationNorm

from mas_envs.integrations.torchrl_env import GROUP, LeaderFollowerTorchRLEnv
from mas_envs.presets import list_scenarios, make_scenario
from mas_envs.scenario import Scenario


@dataclass
class TaskConfig:
    """The config of a mas-envs task (BenchMARL type-checks task configs with a dataclass)."""

    decision_interval: int = 10
    action_limit: float = 1.0
    normalize_obs: bool = True
    overrides: dict = field(default_factory=dict)


#: the observation-normalisation rollout: envs, action std (a policy's initial spread) and the
#: floor of a feature's std (a feature constant over the rollout is only centred)
NORM_ENVS, NORM_ACTION_STD, NORM_MIN_STD = 32, 0.14, 1e-2


def _scenario(preset: str, overrides: dict) -> Scenario:
    """The preset with the overrides (a ``name`` among them is the scenario's name)."""
    base = make_scenario(preset)
    return base.replace(**overrides) if overrides else base


def _normalization_stats(preset: str, cfg: dict) -> dict:
    import torch

    env = LeaderFollowerTorchRLEnv(
        _scenario(preset, cfg["overrides"]), n_envs=NORM_ENVS,
        decision_interval=cfg["decision_interval"], action_limit=cfg["action_limit"], seed=0,
    )  # fmt: skip
    gen = torch.Generator().manual_seed(0)
    lim = cfg["action_limit"]
    keys = ((GROUP, "observation"), "state")
    seen: dict = {k: [] for k in keys}
    td = env.reset()
    for _ in range(math.ceil(env.scenario.max_steps / cfg["decision_interval"])):
        a = torch.randn(env.action_spec[GROUP, "action"].shape, generator=gen)
        td.set((GROUP, "action"), (a * NORM_ACTION_STD * lim).clamp(-lim, lim))
        td = env.step(td)["next"]
        for k in keys:
            seen[k].append(td.get(k).reshape(-1, td.get(k).shape[-1]))
        if td["done"].any():  # a diverged env: the stats of the decisions so far
            break
    out = {}
    for k in keys:
        x = torch.cat(seen[k])
        out[k] = (x.mean(0), x.std(0).clamp_min(NORM_MIN_STD))
    return out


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
        scenario = _scenario(preset_of(self.name), cfg["overrides"])

        def make() -> EnvBase:
            return LeaderFollowerTorchRLEnv(
                scenario, n_envs=num_envs, decision_interval=cfg["decision_interval"],
                action_limit=cfg["action_limit"], device=device, seed=seed,
            )  # fmt: skip

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def get_env_transforms(self, env: EnvBase) -> list:
        if not self._config()["normalize_obs"]:
            return []
        stats = self.normalization_stats()
        return [
            ObservationNorm(loc=loc, scale=scale, in_keys=[key], standard_normal=True)
            for key, (loc, scale) in stats.items()
        ]

    def normalization_stats(self) -> dict:
        """``{key: (mean, std)}`` of the observations and the state over one episode of
        :data:`NORM_ENVS` envs (seed 0) under Gaussian actions of std :data:`NORM_ACTION_STD`;
        the std is floored at :data:`NORM_MIN_STD`."""
        if getattr(self, "_norm_stats", None) is None:
            self._norm_stats = _normalization_stats(preset_of(self.name), self._config())
        return self._norm_stats

    def max_steps(self, env: EnvBase) -> int:
        cfg = self._config()
        scenario = _scenario(preset_of(self.name), cfg["overrides"])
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


def task_of(scenario: str, config: dict | None = None) -> TaskClass:
    """The task of ``scenario``: a preset name (``"randomized"``), or a scenario file
    ``{base: PRESET, overrides: {PATH: VALUE, ...}}`` — the preset's task with the file's
    overrides, joined to ``config["overrides"]`` (where both set a path, the config's wins).
    A file whose ``base`` is not a preset (a full scenario, another file) has no task."""
    config = copy.deepcopy(dict(config or {}))
    preset, overrides = scenario, {}
    if scenario.endswith((".yaml", ".yml")):
        from mas_envs.config.validation import read_yaml

        data = read_yaml(scenario)
        if not (isinstance(data, dict) and set(data) <= {"base", "overrides"}
                and isinstance(data.get("base"), str)):  # fmt: skip
            raise ValueError(f"{scenario}: a task needs a file of 'base: PRESET' and 'overrides'")
        preset, overrides = data["base"], dict(data.get("overrides") or {})
    name = preset.upper().replace("-", "_")
    if name not in MasEnvsTask.__members__:
        raise ValueError(f"{scenario}: {preset!r} is not a preset (tasks: {list_scenarios()})")
    config["overrides"] = {**overrides, **config.get("overrides", {})}
    _scenario(preset, config["overrides"])  # validated here, not in the first env
    return MasEnvsTask[name].get_task(config=config)


__all__ = ["GROUP", "MasEnvsClass", "MasEnvsTask", "TaskConfig", "preset_of", "task_of"]
