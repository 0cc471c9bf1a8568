"""The versioned PettingZoo entry point (mas_envs/leader_follower_v0.py): its parallel env and
its AEC env (PettingZoo's API test), with the render mode RLlib's wrapper passes."""

from __future__ import annotations

import pytest

from tests.conftest import AGENTS


def test_versioned_entry_point():
    from mas_envs import leader_follower_v0

    env = leader_follower_v0.parallel_env("paper-nominal")
    assert env.possible_agents == AGENTS
    assert env.metadata["name"] == "leader_follower_v0"


def test_aec_env_and_render_mode_argument():
    from pettingzoo.test import api_test

    from mas_envs import leader_follower_v0

    aec = leader_follower_v0.env("paper-nominal", duration=0.2)
    api_test(aec, num_cycles=30)
    penv = leader_follower_v0.parallel_env("paper-nominal", render_mode="rgb_array", duration=0.2)
    penv.reset(seed=0)
    assert penv.render("rgb_array").ndim == 3  # RLlib's wrapper passes the mode
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        penv.render("human")
