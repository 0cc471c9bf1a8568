"""Rendering (mas_envs/envs/render.py): the ``rgb_array`` trajectory image of the parallel and
the Gymnasium views, and the refused render modes."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from mas_envs import parallel_env
from tests.helpers import pd_actions


def test_render_rgb_array():
    env = parallel_env("paper-fault-attack", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, *_ = env.step(pd_actions(env, obs))
    img = env.render()
    assert isinstance(img, np.ndarray) and img.dtype == np.uint8
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 5 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20
    # coloured trajectory lines, not only grey axes
    rgb = img.astype(int)
    assert (np.abs(rgb[..., 0] - rgb[..., 2]) > 60).sum() > 100
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("paper-nominal", render_mode="human")
    with pytest.warns(UserWarning, match="render_mode"):
        assert parallel_env("paper-nominal").render() is None


def test_gym_render_rgb_array():
    env = gymnasium.make(
        "mas_envs/LeaderFollower-v0", scenario="paper-nominal", render_mode="rgb_array"
    )
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.full(4, 0.1, np.float32))
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.std() > 5
