"""A native Stable-Baselines3 VecEnv of the adversary game: attackers train at core speed.

Every (env, follower) pair is one slot, as in :class:`~mas_envs.integrations.vec_env.MultiAgentVecEnv`:
``num_envs = E·N``, slot ``e·N + i`` is ``attacker_{i+1}`` of env ``e``, acting in
``Box(-1, 1, (3,))`` (Γ_i/Γ̄, Ω_i/Ω̄, jam) on its ``(2m + 5,)`` observation
(:mod:`mas_envs.adversary.core`). One step is one attacker decision of ``decision_interval``
control steps; every slot of env ``e`` gets the zero-sum reward ``-R_e``. When env ``e`` ends
(divergence of the defenders: terminated, the time limit: truncated) its slots are done
together, their infos carry ``terminal_observation`` and ``TimeLimit.truncated``, and env
``e`` is reset on the spot (with the defender's state of that env).

SB3 is imported here only (lazily, not by ``import mas_envs``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from mas_envs.adversary.core import AdversaryCore
from mas_envs.envs.actions import validate_action_array
from mas_envs.integrations.vec_env import SlotVecEnv


class AdversaryVecEnv(SlotVecEnv):
    """``E`` adversary games × ``N`` attackers as ``E·N`` SB3 slots."""

    def __init__(
        self, scenario: Any = "paper-fault-attack", defender: Any = "adaptive-fuzzy",
        budget: Any = "paper", n_envs: int = 8, decision_interval: int = 10,
        objective: str = "reward", **overrides: Any,
    ):  # fmt: skip
        self.game = AdversaryCore(scenario, defender, budget, n_envs, decision_interval, objective,
                                  **overrides)  # fmt: skip
        self.core, self.scenario = self.game.core, self.game.scenario
        self.decision_interval = self.game.decision_interval
        self.observation_layout = dict(self.game.layout)
        obs_space = spaces.Box(-np.inf, np.inf, (self.game.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self._init_slots(n_envs, self.game.n_agents, obs_space, act_space)

    def reset(self) -> np.ndarray:
        obs = self.game.reset(seeds=self._env_seeds)
        self._env_seeds = [None] * self.n_envs_batched
        self._obs = obs
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._flat(obs)

    def step_async(self, actions: np.ndarray) -> None:
        a = validate_action_array(np.asarray(actions).reshape(-1, 3), (self.num_envs, 3),
                                  "actions")  # fmt: skip
        self._actions = a.reshape(self.n_envs_batched, self.n_agents, 3)

    def step_wait(self):
        if self._actions is None or self._obs is None:
            raise RuntimeError("step_wait() without reset() and step_async()")
        out = self.game.step(self._actions)
        term, trunc = out["terminated"], out["truncated"]
        done_env = term | trunc
        obs = out["obs"]
        rewards = out["reward"].reshape(-1).astype(np.float32)
        dones = np.repeat(done_env, self.n_agents)
        infos = self._end_infos(obs, done_env, term, out["result"])
        if done_env.any():
            new_obs = self.game.reset(mask=done_env)
            obs = obs.copy()
            obs[done_env] = new_obs[done_env]
        self._obs = obs
        self._actions = None
        return self._flat(obs), rewards, dones, infos
