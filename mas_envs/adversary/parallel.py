"""PettingZoo views of the adversary game (one env): :class:`AdversaryParallelEnv`, the
attackers ``attacker_1 … attacker_N`` against a fixed defender, and :class:`GameParallelEnv`,
the followers *and* the attackers as agents of one mixed game (self-play, MARL).

Spaces (m the plant's order; the layouts in :mod:`mas_envs.adversary.core`):

| agent | action | observation |
|---|---|---|
| ``attacker_i`` | ``Box(-1, 1, (3,), float32)``: Γ_i/Γ̄, Ω_i/Ω̄, jam (> 0: jam) | ``Box(-inf, inf, (2m+5,))`` |
| ``follower_i`` (game) | ``Box(-1, 1, (1,), float32)``: u_i/u_max | the follower's own, as in ``parallel_env`` |

One ``step()`` is one decision of ``decision_interval`` control steps. Actions outside the
box are clipped, and the budget is enforced whatever they are (the jam's duty counted per
follower over the episode); NaN/inf, a wrong shape or a missing or unknown agent raise and
change nothing. Infos follow the defenders' info rule (:mod:`mas_envs.envs.info`) for the last
control step — ``sensor_gain``, ``channel_injection``, ``links_blocked``, ``tracking_error``, …
— plus ``attack`` (the channel values applied: sensor, injection, jam) and ``jam_left``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mas_envs.adversary.core import AdversaryCore
from mas_envs.envs.actions import validate_action_dict, validate_vector_actions
from mas_envs.envs.info import agent_infos


class _GameBase(ParallelEnv):
    metadata = {"name": "mas_envs_adversary_v0", "render_modes": [], "is_parallelizable": True}

    def _setup(self, game: AdversaryCore) -> None:
        self.game = game
        self.scenario = game.scenario
        n = game.n_agents
        self.attackers = [f"attacker_{i + 1}" for i in range(n)]
        self.followers = [f"follower_{i + 1}" for i in range(n)]
        self._att_obs = spaces.Box(-np.inf, np.inf, (game.obs_dim,), np.float32)
        self._att_act = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.agents: list[str] = []
        self.render_mode = None

    def observation_space(self, agent: str) -> spaces.Space:
        return self._spaces(agent)[0]

    def action_space(self, agent: str) -> spaces.Space:
        return self._spaces(agent)[1]

    def _spaces(self, agent: str):
        if agent in self.attackers:
            return self._att_obs, self._att_act
        if agent in self.followers and agent in self.possible_agents:
            return self._fol_obs, self._fol_act
        raise KeyError(f"unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}")

    def _infos(self, res, out=None) -> dict[str, dict[str, Any]]:
        g = self.game
        base = agent_infos(g.core, res, 0) if res is not None else [{} for _ in self.attackers]
        infos = {}
        for i, name in enumerate(self.attackers):
            info = dict(base[i])
            info["attack"] = {c: float(v[0, i]) for c, v in g.applied.items()}
            info["jam_left"] = int(g.jam_left[0, i])
            if out is not None:
                info["team_reward"] = float(out["team_reward"][0])
            infos[name] = info
        return infos

    def close(self) -> None:
        pass


class AdversaryParallelEnv(_GameBase):
    """The attackers of :class:`~mas_envs.adversary.core.AdversaryCore` (one env) as a
    PettingZoo ParallelEnv; the zero-sum reward ``-R`` (R the defenders' team reward)."""

    def __init__(self, scenario: Any = "paper-fault-attack", defender: Any = "adaptive-fuzzy",
                 budget: Any = "paper", decision_interval: int = 10, objective: str = "reward",
                 **overrides: Any):  # fmt: skip
        self._setup(AdversaryCore(scenario, defender, budget, 1, decision_interval, objective,
                                  **overrides))  # fmt: skip
        self.possible_agents = list(self.attackers)

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.game.reset(seeds=None if seed is None else [seed])
        self.agents = list(self.possible_agents)
        return ({a: obs[0, i] for i, a in enumerate(self.attackers)},
                self._infos(self.game.core.initial_result()))  # fmt: skip

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() after the episode ended; call reset()")
        a = validate_vector_actions(actions, self.agents, 3)
        out = self.game.step(a[None])
        term, trunc = bool(out["terminated"][0]), bool(out["truncated"][0])
        obs = {a: out["obs"][0, i] for i, a in enumerate(self.attackers)}
        rew = {a: float(out["reward"][0, i]) for i, a in enumerate(self.attackers)}
        terms = {a: term for a in self.attackers}
        truncs = {a: trunc for a in self.attackers}
        infos = self._infos(out["result"], out)
        if term or trunc:
            self.agents = []
        return obs, rew, terms, truncs, infos


class GameParallelEnv(_GameBase):
    """Followers and attackers as agents of one ParallelEnv: ``follower_i`` rewards are the
    defenders' own (summed over the decision), ``attacker_i`` rewards ``-R``."""

    def __init__(self, scenario: Any = "paper-fault-attack", budget: Any = "paper",
                 decision_interval: int = 10, **overrides: Any):  # fmt: skip
        self._setup(AdversaryCore(scenario, None, budget, 1, decision_interval, **overrides))
        core = self.game.core
        self._fol_obs = spaces.Box(-np.inf, np.inf, (core.obs_dim,), np.float32)
        self._fol_act = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.possible_agents = self.followers + self.attackers
        self.observation_layout = dict(core.layout)

    def _obs(self, att: np.ndarray, fol: np.ndarray) -> dict:
        out = {a: fol[0, i].astype(np.float32) for i, a in enumerate(self.followers)}
        out.update({a: att[0, i] for i, a in enumerate(self.attackers)})
        return out

    def reset(self, seed: int | None = None, options: dict | None = None):
        att = self.game.reset(seeds=None if seed is None else [seed])
        self.agents = list(self.possible_agents)
        res = self.game.core.initial_result()
        infos = self._infos(res)
        infos.update({f: dict(i) for f, i in zip(self.followers, agent_infos(self.game.core, res))})
        return self._obs(att, self.game._obs), infos

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() after the episode ended; call reset()")
        if not isinstance(actions, dict):
            raise TypeError(
                f"actions must be a dict {{agent: action}}, got {type(actions).__name__}"
            )
        extra = [k for k in actions if k not in self.agents]
        if extra:
            raise KeyError(f"actions given for unknown or finished agent(s) {extra}; live "
                           f"agents: {self.agents}")  # fmt: skip
        a = validate_vector_actions({k: v for k, v in actions.items() if k in self.attackers},
                                    self.attackers, 3)  # fmt: skip
        u = validate_action_dict({k: v for k, v in actions.items() if k in self.followers},
                                 self.followers)  # fmt: skip
        out = self.game.step(a[None], u[None])
        term, trunc = bool(out["terminated"][0]), bool(out["truncated"][0])
        rew = {f: float(out["follower_reward"][0, i]) for i, f in enumerate(self.followers)}
        rew.update({a: float(out["reward"][0, i]) for i, a in enumerate(self.attackers)})
        infos = self._infos(out["result"], out)
        infos.update({f: dict(i) for f, i in
                      zip(self.followers, agent_infos(self.game.core, out["result"]))})  # fmt: skip
        if term or trunc:
            self.agents = []
        return (self._obs(out["obs"], out["defender_obs"]), rew,
                {a: term for a in self.possible_agents}, {a: trunc for a in self.possible_agents},
                infos)  # fmt: skip
