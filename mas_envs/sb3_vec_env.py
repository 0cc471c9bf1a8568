"""A native Stable-Baselines3 VecEnv over the batched core (parameter sharing).

Every (env, follower) pair is one slot: ``num_envs = E·N``, slot ``e·N + i`` is follower
``i+1`` of env ``e``. One shared policy acts in every slot on that follower's own
observation (decentralised execution). When env ``e`` ends (time limit or divergence) all its
N slots are done together, their ``infos`` carry ``terminal_observation`` and
``TimeLimit.truncated`` (True only on the time limit), and env ``e`` is reset on the spot.

Optional residual mode: ``residual="adaptive-fuzzy"`` runs that analytic controller inside
the VecEnv and applies ``a = clip(a_ctl + residual_scale·a_rl, -1, 1)``, so the RL policy
learns a correction to the analytic law; the controller sees the same observations.

SB3 is imported here only (lazily, not by ``import mas_envs``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from mas_envs.core.batched import BatchedCore
from mas_envs.envs.actions import validate_action_array
from mas_envs.presets import make_scenario


class MultiAgentVecEnv(VecEnv):
    """``E`` batched envs × ``N`` followers as ``E·N`` SB3 slots."""

    def __init__(
        self,
        scenario: Any = "paper-fault-attack",
        n_envs: int = 8,
        residual: str | None = None,
        residual_scale: float = 0.2,
        **overrides: Any,
    ):
        self.scenario = make_scenario(scenario, **overrides)
        self.core = BatchedCore(self.scenario, n_envs)
        self.n_envs_batched = n_envs
        self.n_agents = self.scenario.n_agents
        self.observation_layout = dict(self.core.layout)
        obs_space = spaces.Box(-np.inf, np.inf, (self.core.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.render_mode = None
        super().__init__(n_envs * self.n_agents, obs_space, act_space)
        self.residual_scale = float(residual_scale)
        self.residual = None
        if residual is not None:
            import controllers

            if not 0 < self.residual_scale <= 2:
                raise ValueError(
                    f"residual_scale = {residual_scale} is not allowed; allowed: (0, 2]"
                )
            self.residual = controllers.make(residual, self.core, n_envs=n_envs)
        self._env_seeds: list[int | None] = [None] * n_envs
        self._actions: np.ndarray | None = None
        self._obs: np.ndarray | None = None

    # ------------------------------------------------------------------ seeding
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Env ``e`` is reset with ``seed + e`` at the next :meth:`reset` (BatchedCore's
        convention, so env 0 matches a ParallelEnv reset with ``seed``)."""
        if seed is None:
            self._env_seeds = [None] * self.n_envs_batched
        else:
            self._env_seeds = [int(seed) + e for e in range(self.n_envs_batched)]
        return [s for s in self._env_seeds for _ in range(self.n_agents)]  # one per slot

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        obs = self.core.reset(seeds=self._env_seeds)
        self._env_seeds = [None] * self.n_envs_batched
        if self.residual is not None:
            self.residual.reset()
        self._obs = obs
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._flat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        a = validate_action_array(np.asarray(actions).reshape(-1), (self.num_envs,), "actions")
        self._actions = a.reshape(self.n_envs_batched, self.n_agents)

    def step_wait(self):
        if self._actions is None or self._obs is None:
            raise RuntimeError("step_wait() without reset() and step_async()")
        a = self._actions
        if self.residual is not None:
            a = np.clip(self.residual.act_batch(self._obs) + self.residual_scale * a, -1.0, 1.0)
            # the combined action passes through float32 like every action on the float32 Box
            # (and like training.rollout), so a zero correction reproduces the controller's run
            a = a.astype(np.float32).astype(np.float64)
        res = self.core.step(a * self.scenario.u_max)
        done_env = res.terminated | res.truncated
        obs = res.obs
        rewards = res.reward.reshape(-1).astype(np.float32)
        dones = np.repeat(done_env, self.n_agents)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done_env.any():
            idx = np.flatnonzero(done_env)
            for e in idx:
                for i in range(self.n_agents):
                    slot = e * self.n_agents + i
                    infos[slot] = {
                        "terminal_observation": obs[e, i].copy(),
                        "TimeLimit.truncated": bool(res.truncated[e] and not res.terminated[e]),
                        "diverged": bool(res.diverged[e]),
                        "tracking_error": float(res.tracking_error[e, i]),
                    }
            new_obs = self.core.reset(mask=done_env)
            obs = obs.copy()
            obs[done_env] = new_obs[done_env]
            if self.residual is not None:
                self.residual.reset(done_env)
        self._obs = obs
        self._actions = None
        return self._flat(obs), rewards, dones, infos

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, -1).astype(np.float32, copy=False)

    def close(self) -> None:
        pass

    # ------------------------------------------------------------------ attributes
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        """The slots share one simulator: the method runs once, its result is repeated."""
        result = getattr(self, method_name)(*args, **kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]
