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
        obs = self._autoreset(obs, done_env, lambda mask: self.game.reset(mask=mask))
        return self._flat(obs), rewards, dones, infos


class DefenderVecEnv(SlotVecEnv):
    """The followers' side of the adversary game as ``E·N`` SB3 slots, against ``attacker``:
    a policy over the attackers' observations (``act_batch(obs) -> (E, N, 3)``, e.g. a trained
    attacker that keeps learning elsewhere), swapped with :meth:`set_attacker`, or None (no
    attack). Slot ``e·N + i`` is ``follower_{i+1}`` of env ``e``, with the follower's own
    observation, action ``Box(-1, 1, (1,))`` and reward (docs/model.md §10), as in
    :class:`~mas_envs.integrations.vec_env.MultiAgentVecEnv`.

    One step is one decision of the followers (``decision_interval`` control steps); the
    attacker decides every ``attacker_interval`` control steps (a multiple of it) and its
    action is held in between. Only the first ``round(attacked_share·E)`` envs are attacked;
    the others run the scenario without the channels the budget holds, so that the followers
    keep meeting the unattacked task. ``action_transform`` as in ``MultiAgentVecEnv`` (a
    residual law).
    """

    def __init__(
        self, scenario: Any = "randomized", attacker: Any = None, budget: Any = "paper",
        n_envs: int = 8, decision_interval: int = 10, attacker_interval: int = 10,
        attacked_share: float = 1.0, action_transform: Any = None, **overrides: Any,
    ):  # fmt: skip
        if attacker_interval % decision_interval:
            raise ValueError(
                f"attacker_interval = {attacker_interval} is not a multiple of decision_interval "
                f"= {decision_interval}"
            )
        if not 0.0 <= float(attacked_share) <= 1.0:
            raise ValueError(f"attacked_share = {attacked_share!r} is not allowed; allowed: [0, 1]")
        self.game = AdversaryCore(scenario, None, budget, n_envs, decision_interval, **overrides)
        self.core, self.scenario = self.game.core, self.game.scenario
        self.decision_interval, self.attacker_interval = decision_interval, attacker_interval
        self.attacked = np.arange(n_envs) < round(float(attacked_share) * n_envs)
        self.observation_layout = dict(self.core.layout)
        obs_space = spaces.Box(-np.inf, np.inf, (self.core.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._init_slots(n_envs, self.game.n_agents, obs_space, act_space)
        self.action_transform = action_transform
        self.attacker = attacker
        self._attack = np.zeros((n_envs, self.n_agents, 3))
        self._att_obs: np.ndarray | None = None

    def set_attacker(self, attacker: Any) -> None:
        """Play against ``attacker`` (a policy with ``act_batch``, or None) from the next
        attacker decision on."""
        self.attacker = attacker

    def reset(self) -> np.ndarray:
        self._att_obs = self.game.reset(seeds=self._env_seeds)
        self._env_seeds = [None] * self.n_envs_batched
        if self.action_transform is not None:
            self.action_transform.reset()
        self._obs = self.game._obs
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._flat(self._obs)

    def step_async(self, actions: np.ndarray) -> None:
        a = validate_action_array(np.asarray(actions).reshape(-1), (self.num_envs,), "actions")
        self._actions = a.reshape(self.n_envs_batched, self.n_agents)

    def _attacker_actions(self) -> np.ndarray:
        due = self.core.steps % self.attacker_interval == 0  # envs at an attacker decision
        if due.any():
            new = (np.zeros_like(self._attack) if self.attacker is None
                   else np.asarray(self.attacker.act_batch(self._att_obs), float))  # fmt: skip
            new[~self.attacked] = 0.0
            new[~self.attacked, :, 2] = -1.0  # no jam
            self._attack[due] = new[due]
        return self._attack

    def step_wait(self):
        if self._actions is None or self._obs is None:
            raise RuntimeError("step_wait() without reset() and step_async()")
        a = self._actions
        if self.action_transform is not None:
            a = self.action_transform.compose(self._obs, a)
        out = self.game.step(self._attacker_actions(), defender_actions=a)
        term, trunc = out["terminated"], out["truncated"]
        done_env = term | trunc
        obs = out["defender_obs"]
        self._att_obs = out["obs"]
        rewards = out["follower_reward"].reshape(-1).astype(np.float32)
        dones = np.repeat(done_env, self.n_agents)
        infos = self._end_infos(obs, done_env, term, out["result"])
        obs = self._autoreset(obs, done_env, self._reset_envs)
        return self._flat(obs), rewards, dones, infos

    def _reset_envs(self, mask: np.ndarray) -> np.ndarray:
        """Reset the games in ``mask``: the attackers' observations kept, the followers'
        returned."""
        self._att_obs = self.game.reset(mask=mask)
        return self.game._obs
