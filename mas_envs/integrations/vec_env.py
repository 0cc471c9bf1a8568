"""A native Stable-Baselines3 VecEnv over the batched core (parameter sharing).

Every (env, follower) pair is one slot: ``num_envs = E·N``, slot ``e·N + i`` is follower
``i+1`` of env ``e``. One shared policy acts in every slot on that follower's own
observation (decentralised execution). When env ``e`` ends (time limit or divergence) all its
N slots are done together, their ``infos`` carry ``terminal_observation`` and
``TimeLimit.truncated`` (True only on the time limit), and env ``e`` is reset on the spot.

``decision_interval=k`` holds each action for ``k`` control steps and returns the summed
reward (:meth:`BatchedCore.step_held`); an env that ends inside its hold is reset after the
others finish theirs, so it never cuts their holds short.

``action_limit=s`` (0 < s <= 1, default 1) bounds the agent's action space to ``Box(-s, s)``:
the command stays ``u = a·u_max`` but ``|u| <= s·u_max`` (docs/model.md §2); actions outside
are clipped to ``±s``. Off-policy learners (SAC, TD3) squash into the action space, so their
exploration and their critic's action range shrink with it.

Optional ``action_transform``: an object with ``compose(obs (E, N, D), a (E, N)) -> a``
and ``reset(mask=None)`` that turns the agent's action into the applied one — e.g.
:class:`training.residual.ResidualPolicy` (``clip(a_ctl + scale·a_rl, -1, 1)``, the RL
policy learns a correction to an analytic law). The env package knows nothing of
controllers; the transform is built by whoever trains.

SB3 is imported here only (lazily, not by ``import mas_envs``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from mas_envs.batched import BatchedCore
from mas_envs.config.validation import check_action_limit, check_decision_interval
from mas_envs.envs.actions import validate_action_array
from mas_envs.presets import make_scenario


class SlotVecEnv(VecEnv):
    """``E`` batched envs × ``N`` agents as ``E·N`` SB3 slots sharing one simulator: seeding,
    the attribute methods and the flat observations (subclasses: reset and step)."""

    def _init_slots(self, n_envs: int, n_agents: int, obs_space, act_space) -> None:
        self.n_envs_batched, self.n_agents = n_envs, n_agents
        self.render_mode = None
        super().__init__(n_envs * n_agents, obs_space, act_space)
        self._env_seeds: list[int | None] = [None] * n_envs
        self._actions: np.ndarray | None = None
        self._obs: np.ndarray | None = None

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Env ``e`` is reset with ``seed + e`` at the next :meth:`reset` (BatchedCore's
        convention, so env 0 matches a ParallelEnv reset with ``seed``)."""
        if seed is None:
            self._env_seeds = [None] * self.n_envs_batched
        else:
            self._env_seeds = [int(seed) + e for e in range(self.n_envs_batched)]
        return [s for s in self._env_seeds for _ in range(self.n_agents)]  # one per slot

    def _end_infos(self, obs: np.ndarray, done_env: np.ndarray, terminated: np.ndarray,
                   res: Any) -> list[dict[str, Any]]:  # fmt: skip
        """Per-slot infos: for the slots of an env that ended, its ``terminal_observation``,
        ``TimeLimit.truncated`` (the time limit, not a divergence), ``diverged`` and the
        follower's ``tracking_error`` (``res`` the last control step's StepResult)."""
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for e in np.flatnonzero(done_env):
            for i in range(self.n_agents):
                infos[e * self.n_agents + i] = {
                    "terminal_observation": obs[e, i].copy(),
                    "TimeLimit.truncated": not bool(terminated[e]),
                    "diverged": bool(res.diverged[e]),
                    "tracking_error": float(res.tracking_error[e, i]),
                }
        return infos

    def _autoreset(self, obs: np.ndarray, done_env: np.ndarray, reset: Any) -> np.ndarray:
        """End a step: the envs in ``done_env`` are reset on the spot (``reset(mask)`` returns
        every env's observation; the other envs' rows are kept) with their action transform,
        if any; returns the observations the step hands back."""
        if done_env.any():
            new = reset(done_env)
            obs = obs.copy()
            obs[done_env] = new[done_env]
            transform = getattr(self, "action_transform", None)
            if transform is not None:
                transform.reset(done_env)
        self._obs, self._actions = obs, None
        return obs

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, -1).astype(np.float32)  # a copy: the caller's

    def close(self) -> None:
        pass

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


class MultiAgentVecEnv(SlotVecEnv):
    """``E`` batched envs × ``N`` followers as ``E·N`` SB3 slots."""

    def __init__(
        self,
        scenario: Any = "paper-fault-attack",
        n_envs: int = 8,
        decision_interval: int = 1,
        action_transform: Any = None,
        action_limit: float = 1.0,
        **overrides: Any,
    ):
        self.decision_interval = check_decision_interval(decision_interval)
        self.action_limit = check_action_limit(action_limit)
        self.scenario = make_scenario(scenario, **overrides)
        self.core = BatchedCore(self.scenario, n_envs)
        self.observation_layout = dict(self.core.layout)
        obs_space = spaces.Box(-np.inf, np.inf, (self.core.obs_dim,), np.float32)
        s = self.action_limit
        act_space = spaces.Box(-s, s, (1,), np.float32)
        self._init_slots(n_envs, self.scenario.n_agents, obs_space, act_space)
        if action_transform is not None and not (
            hasattr(action_transform, "compose") and hasattr(action_transform, "reset")
        ):
            raise TypeError(
                "action_transform must have compose(obs, actions) and reset(mask) methods, "
                f"got {type(action_transform).__name__}"
            )
        self.action_transform = action_transform

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        obs = self.core.reset(seeds=self._env_seeds)
        self._env_seeds = [None] * self.n_envs_batched
        if self.action_transform is not None:
            self.action_transform.reset()
        self._obs = obs
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._flat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        a = validate_action_array(np.asarray(actions).reshape(-1), (self.num_envs,), "actions")
        if self.action_limit < 1.0:
            a = np.clip(a, -self.action_limit, self.action_limit)
        self._actions = a.reshape(self.n_envs_batched, self.n_agents)

    def step_wait(self):
        if self._actions is None or self._obs is None:
            raise RuntimeError("step_wait() without reset() and step_async()")
        a = self._actions
        if self.action_transform is not None:
            a = self.action_transform.compose(self._obs, a)
        res = self.core.step_held(a * self.scenario.u_max, self.decision_interval)
        done_env = res.terminated | res.truncated
        obs = res.obs
        rewards = res.reward.reshape(-1).astype(np.float32)
        dones = np.repeat(done_env, self.n_agents)
        infos = self._end_infos(obs, done_env, res.terminated, res)
        obs = self._autoreset(obs, done_env, lambda mask: self.core.reset(mask=mask))
        return self._flat(obs), rewards, dones, infos
