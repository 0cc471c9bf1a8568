"""The training configuration (training/config.py, ``TrainConfig``): the per-algorithm
``action_limit`` and ``decision_interval`` defaults, and a run written before they existed."""

from __future__ import annotations

import pytest

from tests.helpers import write_config
from training.config import TrainConfig


def test_off_policy_defaults_bound_the_action_space():
    """SAC, TQC and CrossQ act in Box(-0.4, 0.4) (|u| <= 20) by default, PPO and TD3 (which
    the bound did not help) in the full range; switching algo resets the default, an explicit
    value stays (docs/offpolicy.md)."""
    for algo in ("sac", "tqc", "crossq"):
        assert TrainConfig(algo=algo).action_limit == 0.4, algo
    assert TrainConfig().action_limit == TrainConfig(algo="td3").action_limit == 1.0
    assert TrainConfig(algo="sac").updated(algo="ppo").action_limit == 1.0
    assert TrainConfig(algo="ppo", action_limit=0.5).updated(algo="sac").action_limit == 0.5
    with pytest.raises(ValueError, match="action_limit"):
        TrainConfig(algo="sac", action_limit=1.5)


def test_sac_decides_every_two_control_steps_by_default():
    """SAC's default decision interval is 2 (0.02 s: its lowest plateau, docs/offpolicy.md),
    every other learner's 10; switching algo resets the default, an explicit value stays, and
    a run's saved interval is what it loads with."""
    assert TrainConfig(algo="sac").decision_interval == 2
    for algo in ("ppo", "td3", "tqc", "crossq", "recurrent-ppo"):
        assert TrainConfig(algo=algo).decision_interval == 10, algo
    assert TrainConfig(algo="sac").updated(algo="ppo").decision_interval == 10
    assert TrainConfig(algo="ppo").updated(algo="sac").decision_interval == 2
    assert TrainConfig(algo="sac", decision_interval=10).decision_interval == 10
    assert TrainConfig(algo="ppo", decision_interval=5).updated(algo="sac").decision_interval == 5
    with pytest.raises(ValueError, match="decision_interval"):
        TrainConfig(algo="sac", decision_interval=0)


def test_a_run_config_without_its_interval_loads_with_10(tmp_path):
    """A run's config.yaml records its interval; one without it (a hand-made one) loads with
    10, not the algorithm's default; a --config file takes the default."""
    sac = TrainConfig(algo="sac").to_dict()
    assert TrainConfig.from_run(write_config(tmp_path / "a.yaml", **sac)).decision_interval == 2
    sac.pop("decision_interval")
    path = write_config(tmp_path / "b.yaml", **sac)
    assert TrainConfig.from_run(path).decision_interval == 10
    assert TrainConfig.from_yaml(path).decision_interval == 2  # a --config file: the default


@pytest.mark.slow
def test_a_run_config_without_action_limit_loads_with_the_full_range(tmp_path):
    """A run's config.yaml without ``action_limit`` records a policy that acted in Box(-1, 1):
    it loads so, not with the algorithm's default; a --config file takes the default."""
    cfg = TrainConfig(algo="sac").to_dict()
    cfg.pop("action_limit")
    path = write_config(tmp_path / "config.yaml", **cfg)
    assert TrainConfig.from_run(path).action_limit == 1.0
    assert TrainConfig.from_yaml(path).action_limit == 0.4  # a --config file: the default


def test_attacker_and_adversary_fields_are_checked():
    """An attacker run is PPO in shared mode against a named defender within a known budget;
    gSDE is PPO's only; adversarial training needs a known budget and whole rounds."""
    from training.config import TrainConfigError

    cases = [
        ({"defender": "adaptive-fuzzy", "budget": "ful"}, "did you mean 'full'"),
        (
            {"defender": "adaptive-fuzzy", "algo": "sac"},
            "algo = 'sac' is not allowed for an attacker",
        ),
        ({"defender": "adaptive-fuzzy", "attack_objective": "damage"}, "attack_objective"),
        ({"use_sde": True, "algo": "sac"}, "use_sde applies to ppo only"),
        ({"sde_sample_freq": 0}, "sde_sample_freq = 0"),
        ({"adversary": "nope"}, "unknown adversary budget 'nope'"),
        ({"adversary": "full", "adversary_rounds": 0}, "adversary_rounds = 0"),
        ({"adversary": "full", "attacked_share": 1.5}, "attacked_share"),
    ]
    for fields, message in cases:
        with pytest.raises(TrainConfigError, match=message):
            TrainConfig(**fields)
    cfg = TrainConfig(defender="pd", budget="full", use_sde=True, sde_sample_freq=16)
    assert cfg.attacker and TrainConfig.from_dict(cfg.to_dict()) == cfg
