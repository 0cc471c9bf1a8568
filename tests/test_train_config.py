"""The training configuration (training/config.py, ``TrainConfig``): the per-algorithm
``action_limit`` defaults, and a run written before ``action_limit`` existed."""

from __future__ import annotations

import pytest

from tests.helpers import write_config
from training.config import TrainConfig


def test_off_policy_defaults_bound_the_action_space():
    """SAC, TQC and CrossQ act in Box(-0.4, 0.4) (|u| <= 20) by default, PPO and TD3 (which
    the bound did not help) in the full range; switching algo resets the default, an explicit
    value stays (docs/experiments.md)."""
    for algo in ("sac", "tqc", "crossq"):
        assert TrainConfig(algo=algo).action_limit == 0.4, algo
    assert TrainConfig().action_limit == TrainConfig(algo="td3").action_limit == 1.0
    assert TrainConfig(algo="sac").updated(algo="ppo").action_limit == 1.0
    assert TrainConfig(algo="ppo", action_limit=0.5).updated(algo="sac").action_limit == 0.5
    with pytest.raises(ValueError, match="action_limit"):
        TrainConfig(algo="sac", action_limit=1.5)


@pytest.mark.slow
def test_a_run_written_before_action_limit_loads_with_the_full_range(tmp_path):
    """A run's config.yaml without ``action_limit`` (written before it existed) acted in
    Box(-1, 1): it loads so, whatever today's per-algorithm default is."""
    cfg = TrainConfig(algo="sac").to_dict()
    cfg.pop("action_limit")
    path = write_config(tmp_path / "config.yaml", **cfg)
    assert TrainConfig.from_run(path).action_limit == 1.0
    assert TrainConfig.from_yaml(path).action_limit == 0.4  # a --config file: the default
