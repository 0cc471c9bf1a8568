"""Residual RL: the applied action is an analytic law's plus a learned correction,

    a = clip(a_ctl + g·s·a_rl, -1, 1)

with the gate ``g = 1``, or, for a law with a Nussbaum gain and a ``gate = (δ_off, δ_on)``,
``g = clip((δ − δ_off) / (δ_on − δ_off), 0, 1)`` where ``δ`` is the law's direction margin
(the distance of its κ, after the law's step, from a zero of N(κ), where the gain vanishes
or changes sign: ``NussbaumFunction.zero_distance``, controllers/nussbaum.py): the correction
fades out while the law's estimate of the control direction is unsettled and leaves the law
alone there. Written once here (:class:`ResidualPolicy`, built from a training config by
:meth:`ResidualPolicy.from_config`) and used by every path: the native VecEnv in training (as
its ``action_transform``), the centralised Gymnasium view (:class:`ResidualActionWrapper`)
and evaluation (:class:`training.policy.LearnedPolicy`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np


class ResidualPolicy:
    """An analytic controller ``base`` (a :class:`controllers.Policy`) plus ``scale``·correction.

    ``compose(obs (E, N, D), a_rl (E, N)) -> a (E, N)``: the controller acts on ``obs`` (its
    adaptive state advances), the sum is clipped to [-1, 1] and passed through float32 like
    every action on the env's float32 Box, so a zero correction reproduces the controller's
    own run bit for bit. ``reset(mask)`` resets the controller's state. ``gate``: None or
    ``(δ_off, δ_on)`` (module docstring), for a base with ``direction_margin()``.
    """

    def __init__(self, base: Any, scale: float, gate: tuple[float, float] | None = None):
        if not 0 < float(scale) <= 2:
            raise ValueError(f"residual_scale = {scale} is not allowed; allowed: (0, 2]")
        name = getattr(base, "name", type(base).__name__)
        self.gate = (
            None if gate is None else check_gate(gate, name, getattr(base, "nussbaum", None))
        )
        self.base = base
        self.scale = float(scale)

    def compose(self, obs: np.ndarray, a_rl: np.ndarray) -> np.ndarray:
        a_ctl = self.base.act_batch(obs)
        a_rl = self.scale * np.asarray(a_rl, float)
        if self.gate is not None:
            lo, hi = self.gate
            margin = self.base.direction_margin().reshape(a_ctl.shape)
            a_rl = a_rl * np.clip((margin - lo) / (hi - lo), 0.0, 1.0)
        return np.clip(a_ctl + a_rl, -1.0, 1.0).astype(np.float32).astype(np.float64)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.base.reset(mask)

    @classmethod
    def make(cls, controller: str, env: Any, scale: float, n_envs: int | None = None,
             decision_interval: int = 1, gate: tuple[float, float] | None = None,
             ) -> ResidualPolicy:  # fmt: skip
        """``controller`` (a name) built for ``env`` at ``decision_interval``."""
        import controllers

        base = controllers.make(controller, env, n_envs=n_envs, decision_interval=decision_interval)
        return cls(base, scale, gate)

    @classmethod
    def from_config(cls, cfg: Any, env: Any, n_envs: int | None = None) -> ResidualPolicy:
        """The residual a :class:`training.config.TrainConfig` ``cfg`` describes, for ``env``."""
        return cls.make(cfg.residual, env, cfg.residual_scale, n_envs=n_envs,
                        decision_interval=cfg.decision_interval, gate=cfg.residual_gate)  # fmt: skip


def check_gate(gate: Any, law: str, nussbaum: Any) -> tuple[float, float]:
    """``gate`` as ``(δ_off, δ_on)`` for base law ``law`` whose Nussbaum function is
    ``nussbaum`` (None: the law has none), or a ValueError naming what is wrong: a law without
    a Nussbaum gain, not two finite numbers with ``0 <= δ_off < δ_on``, or a ``δ_off`` the
    margin never exceeds (the gate would never open)."""
    if nussbaum is None:
        raise ValueError(
            f"residual_gate needs a base law with a Nussbaum gain; {law} has none "
            "(e.g. adaptive-fuzzy-nussbaum)"
        )
    lo = hi = float("nan")
    if not isinstance(gate, (str, bytes, Mapping)):
        try:
            lo, hi = (float(v) for v in gate)
        except (TypeError, ValueError):
            pass
    if not (0.0 <= lo < hi < float("inf")):
        raise ValueError(
            f"residual_gate = {gate!r} is not allowed; allowed: [off, on], two finite numbers "
            "with 0 <= off < on"
        )
    if lo >= nussbaum.max_zero_distance:
        raise ValueError(
            f"residual_gate = {gate!r} would never open: the margin of {law}'s "
            f"{nussbaum.name} Nussbaum gain is at most {nussbaum.max_zero_distance:.4g}; "
            f"allowed: off below it"
        )
    return lo, hi


class ResidualActionWrapper(gym.Wrapper):
    """The centralised Gymnasium view with :class:`ResidualPolicy` composing the action from
    the last observation. The controller's adaptive state is reset with the env."""

    def __init__(self, env: gym.Env, cfg: Any):
        super().__init__(env)
        inner = env.unwrapped
        self.residual = ResidualPolicy.from_config(cfg, inner, n_envs=1)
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

    extra = {"random_init": True} if cfg.random_init else {}
    env = gym.make(mas_envs.GYM_ID, scenario=cfg.scenario, decision_interval=cfg.decision_interval,
                   action_limit=cfg.action_limit, **extra)  # fmt: skip
    if cfg.residual:
        env = ResidualActionWrapper(env, cfg)
    return env
