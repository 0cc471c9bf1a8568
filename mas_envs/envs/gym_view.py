"""Gymnasium view: one (centralised) agent acting for all followers.

``gymnasium.make("mas_envs/LeaderFollower-v0", scenario=...)`` after ``import mas_envs``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mas_envs.batched import BatchedCore
from mas_envs.config.validation import check_action_limit, check_decision_interval
from mas_envs.envs.actions import validate_action_array
from mas_envs.envs.render import TrajectoryRecorder, check_render_mode, render_episode
from mas_envs.presets import make_scenario
from mas_envs.scenario import Scenario


class LeaderFollowerEnv(gym.Env):
    """Centralised Gymnasium env over the same core as :class:`LeaderFollowerParallelEnv`.

    ## Action space
    ``Box(-1, 1, (N,), float32)``: ``a_i`` is follower i's normalised command
    (``u_i = a_i·u_max``); finite out-of-range values are clipped, NaN/inf and wrong shapes
    raise without changing the env. ``action_limit=s`` (0 < s <= 1, default 1) makes it
    ``Box(-s, s)`` (``|u_i| <= s·u_max``, clipped there; docs/model.md §2).

    ## Observation space
    ``Box(-inf, inf, (N·D,), float32)``: the per-follower observations of the parallel env
    concatenated in follower order; ``observation_layout`` gives one follower's slices and
    ``agent_slices[i]`` the block of follower i.

    ## Rewards
    The mean over followers of the per-follower rewards (see the parallel env).

    ## Decision interval
    ``decision_interval=k`` (default 1, also ``gymnasium.make(..., decision_interval=k)``):
    one ``step()`` holds the action for ``k`` control steps and returns the summed reward.

    ## Episode end
    ``terminated`` on divergence (any |x| > x_limit or non-finite), ``truncated`` at
    ``duration``. ``info`` holds arrays over followers: ``time``, ``state`` (N, m),
    ``tracking_error``, ``u_commanded``, ``u_applied``, ``diverged``, ``gain_fault``,
    ``bias_fault``, ``channel_gain``, ``channel_injection``, ``sensor_gain``.

    ## Version history
    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Scenario = "paper-fault-attack",
        render_mode: str | None = None,
        decision_interval: int = 1,
        action_limit: float = 1.0,
        **overrides: Any,
    ):
        self.render_mode = check_render_mode(render_mode)
        self.decision_interval = check_decision_interval(decision_interval)
        self.action_limit = check_action_limit(action_limit)
        self.scenario = make_scenario(scenario, **overrides)
        self.core = BatchedCore(self.scenario, 1)
        n, d = self.scenario.n_agents, self.core.obs_dim
        self.observation_layout = dict(self.core.layout)
        self.agent_slices = [slice(i * d, (i + 1) * d) for i in range(n)]
        self.observation_space = spaces.Box(-np.inf, np.inf, (n * d,), np.float32)
        self.action_space = spaces.Box(-self.action_limit, self.action_limit, (n,), np.float32)
        self._recorder = TrajectoryRecorder()
        self._ready = False
        self._done = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self.core.reset(seeds=[seed])
        self._ready, self._done = True, False
        self._recorder.clear()
        core = self.core
        if self.render_mode is not None:
            self._recorder.add(core.time[0], core.reference()[0, 0], core.x[0, :, 0], None)
        return obs[0].reshape(-1).copy(), self._info(core.initial_result())  # step()'s keys too

    def step(self, action):
        if not self._ready:
            raise RuntimeError("step() called before reset(); call env.reset() first")
        if self._done:
            raise RuntimeError(
                "step() called after the episode ended (terminated or truncated); call env.reset()"
            )
        a = validate_action_array(action, (self.scenario.n_agents,))
        a = np.clip(a, -self.action_limit, self.action_limit)
        res = self.core.step_held(a[None] * self.scenario.u_max, self.decision_interval)
        info = self._info(res)
        if self.render_mode is not None:
            self._recorder.add(
                res.time[0], self.core.reference()[0, 0], res.state[0, :, 0], res.u_applied[0]
            )
        self._done = bool(res.terminated[0] or res.truncated[0])
        return (
            res.obs[0].reshape(-1).copy(),  # the caller's to mutate
            float(res.reward[0].mean()),
            bool(res.terminated[0]),
            bool(res.truncated[0]),
            info,
        )

    @staticmethod
    def _info(res) -> dict:
        sig = res.signals[0]
        return {
            "time": float(res.time[0]),
            "state": res.state[0].copy(),  # copies: never the simulator's own arrays
            "tracking_error": res.tracking_error[0].copy(),
            "u_commanded": res.u_commanded[0].copy(),
            "u_applied": sig[:, 4].copy(),
            "diverged": bool(res.diverged[0]),
            "gain_fault": sig[:, 0].copy(),
            "bias_fault": sig[:, 1].copy(),
            "channel_gain": sig[:, 2].copy(),
            "channel_injection": sig[:, 3].copy(),
            "sensor_gain": res.gamma[0].copy(),
        }

    def render(self, mode: str | None = None):
        """The episode so far as an RGB array (``render_mode="rgb_array"``)."""
        return render_episode(self, mode)
