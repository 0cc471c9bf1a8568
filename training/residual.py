"""Residual RL on the centralised Gymnasium view: ``a = clip(a_ctl + scale·a_rl, -1, 1)``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class ResidualActionWrapper(gym.Wrapper):
    """Adds the analytic controller's action (computed from the last observation) to the
    agent's scaled correction. The controller's adaptive state is reset with the env."""

    def __init__(self, env: gym.Env, controller: str, scale: float):
        super().__init__(env)
        import controllers

        self.controller = controllers.make(controller, env.unwrapped)
        self.scale = float(scale)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.controller.reset()
        self._obs = obs
        return obs, info

    def step(self, action):
        base, _ = self.controller.predict(self._obs)
        a = np.clip(base + self.scale * np.asarray(action, dtype=np.float32), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(a)
        self._obs = obs
        return obs, reward, terminated, truncated, info


def make_central_env(cfg) -> gym.Env:
    """The Gymnasium view for ``cfg`` (with the residual wrapper when asked)."""
    import mas_envs  # noqa: F401 - registers the id

    env = gym.make(mas_envs.GYM_ID, scenario=cfg.scenario)
    if cfg.residual:
        env = ResidualActionWrapper(env, cfg.residual, cfg.residual_scale)
    return env
