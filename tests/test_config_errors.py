"""The error contract (mas_envs.config.validation): every bad configuration value — of a
scenario, controller gains or a training config — raises a ``ConfigError`` (a ``ValueError``)
of its own kind, naming the field; a bad decision interval is refused by every entry point."""

from __future__ import annotations

import gymnasium
import pytest

import controllers
import mas_envs
from mas_envs import parallel_env
from mas_envs.config.validation import (
    ConfigError,
    ConfigTypeError,
    GainsError,
    ScenarioError,
    TrainConfigError,
)
from mas_envs.integrations.vec_env import MultiAgentVecEnv
from training.config import TrainConfig
from training.evaluation.rollout import rollout


@pytest.mark.parametrize(
    "override, match",
    [
        ({"plant.order": 1}, r"plant.order = 1 is not allowed"),
        ({"reference.kind": "square"}, r"reference"),
        ({"attacks.channel": [{"kind": "random-direction", "end": 12.0}]}, r"random-direction end"),
        ({"attacks.channel": [{"kind": "random-direction", "randomize": {"latest": [10, 12]}}]},
         r"random-direction randomize \['latest'\] is not allowed"),
    ],
)  # fmt: skip
def test_a_bad_scenario_value_is_a_scenario_error(override, match):
    with pytest.raises(ScenarioError, match=match) as info:
        mas_envs.make_scenario("paper-fault-attack", **override)
    assert isinstance(info.value, ConfigError) and isinstance(info.value, ValueError)


def test_a_bad_gain_is_a_gains_error_not_a_scenario_error():
    env = mas_envs.parallel_env("paper-fault-attack")
    with pytest.raises(GainsError, match="kp = -1.0 is out of range") as info:
        controllers.make("pd", env, kp=-1.0)
    assert not isinstance(info.value, ScenarioError)
    with pytest.raises(GainsError, match="unknown gains field 'kpp'; did you mean 'kp'"):
        controllers.make("pd", env, kpp=1.0)
    with pytest.raises(GainsError, match="rho_max"):
        controllers.make("adaptive-fuzzy", env, rho_min=2.0, rho_max=1.0)


def test_a_bad_training_value_is_a_train_config_error():
    with pytest.raises(TrainConfigError, match="gamma = 1.5 is out of range") as info:
        TrainConfig(gamma=1.5)
    assert not isinstance(info.value, ScenarioError)
    with pytest.raises(TrainConfigError, match="did you mean 'n_steps'"):
        TrainConfig.from_dict({"n_step": 64})
    with pytest.raises(ConfigTypeError, match="learning_rate must be a number"):
        TrainConfig.from_dict({"learning_rate": "fast"})


@pytest.mark.parametrize("bad", [0, -2, 1.5, 2.0, True, "3", None])
def test_bad_decision_interval_is_rejected_everywhere(bad):
    from training.config import TrainConfig

    with pytest.raises(ScenarioError, match="decision_interval"):
        parallel_env("paper-nominal", decision_interval=bad)
    with pytest.raises(ScenarioError, match="decision_interval"):
        gymnasium.make(mas_envs.GYM_ID, decision_interval=bad)
    with pytest.raises(ScenarioError, match="decision_interval"):
        MultiAgentVecEnv("paper-nominal", n_envs=1, decision_interval=bad)
    if bad is None:  # None in a training config: the algorithm's default
        assert TrainConfig(decision_interval=bad).decision_interval == 10
    else:
        with pytest.raises(TrainConfigError, match="decision_interval"):  # a ConfigError too
            TrainConfig(decision_interval=bad)
    if bad is not None:  # None: the policy's own rate
        with pytest.raises(ScenarioError, match="decision_interval"):
            rollout("pd", "paper-nominal", 1, decision_interval=bad)
