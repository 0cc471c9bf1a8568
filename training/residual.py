"""Residual RL: the applied action is an analytic law's plus a learned correction,

    a = clip(a_ctl + s·a_rl, -1, 1)

written once here (:class:`ResidualPolicy`) and used by every path: the native VecEnv in
training (as its ``action_transform``), the centralised Gymnasium view
(:class:`ResidualActionWrapper`) and evaluation (:class:`training.policy.LearnedPolicy`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class ResidualPolicy:
    """An analytic controller ``base`` (a :class:`controllers.Policy`) plus ``scale``·correction.

    ``compose(obs (E, N, D), a_rl (E, N)) -> a (E, N)``: the controller acts on ``obs`` (its
    adaptive state advances), the sum is clipped to [-1, 1] and passed through float32 like
    every action on the env's float32 Box, so a zero correction reproduces the controller's
    own run bit for bit. ``reset(mask)`` resets the controller's state.
    """

    def __init__(self, base: Any, scale: float):
        if not 0 < float(scale) <= 2:
            raise ValueError(f"residual_scale = {scale} is not allowed; allowed: (0, 2]")
        self.base = base
        self.scale = float(scale)

    def compose(self, obs: np.ndarray, a_rl: np.ndarray) -> np.ndarray:
        a = np.clip(self.base.act_batch(obs) + self.scale * np.asarray(a_rl, float), -1.0, 1.0)
        return a.astype(np.float32).astype(np.float64)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.base.reset(mask)

    @classmethod
    def make(cls, controller: str, env: Any, scale: float, n_envs: int | None = None,
             decision_interval: int = 1) -> ResidualPolicy:  # fmt: skip
        """``controller`` (a name) built for ``env`` at ``decision_interval``."""
        import controllers

        base = controllers.make(controller, env, n_envs=n_envs, decision_interval=decision_interval)
        return cls(base, scale)


class ResidualActionWrapper(gym.Wrapper):
    """The centralised Gymnasium view with :class:`ResidualPolicy` composing the action from
    the last observation. The controller's adaptive state is reset with the env."""

    def __init__(self, env: gym.Env, controller: str, scale: float):
        super().__init__(env)
        inner = env.unwrapped
        self.residual = ResidualPolicy.make(
            controller, inner, scale, n_envs=1, decision_interval=inner.decision_interval
        )
        self._shape = (1, inner.scenario.n_agents, -1)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.residual.reset()
        self._obs = obs
        return obs, info

    def step(self, action):
        a_rl = np.asarray(action, dtype=np.float32).reshape(1, -1)
        a = self.residual.compose(self._obs.reshape(self._shape), a_rl)[0].astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(a)
        self._obs = obs
        return obs, reward, terminated, truncated, info


def make_central_env(cfg) -> gym.Env:
    """The Gymnasium view for ``cfg`` (with the residual wrapper when asked)."""
    import mas_envs  # noqa: F401 - registers the id

    env = gym.make(mas_envs.GYM_ID, scenario=cfg.scenario, decision_interval=cfg.decision_interval,
                   action_limit=cfg.action_limit)  # fmt: skip
    if cfg.residual:
        env = ResidualActionWrapper(env, cfg.residual, cfg.residual_scale)
    return env
