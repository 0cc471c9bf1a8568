"""A native Gymnasium ``VectorEnv`` over the batched core (the vector entry point).

``gymnasium.make_vec("mas_envs/LeaderFollower-v0", num_envs=E,
vectorization_mode="vector_entry_point")`` builds :class:`LeaderFollowerVectorEnv`: ``E``
copies of the centralised view (:class:`~mas_envs.envs.gym_view.LeaderFollowerEnv`) stepped
by one :class:`~mas_envs.batched.BatchedCore` call instead of ``E`` Python envs.

It returns what ``vectorization_mode="sync"`` returns for the same seeds and actions:

* ``single_observation_space`` ``Box(-inf, inf, (N·D,))`` and ``single_action_space``
  ``Box(-s, s, (N,))`` (the single env's), ``observation_space`` / ``action_space`` their
  batched forms; rewards ``(E,)`` float64 (the mean over followers), ``terminated`` /
  ``truncated`` ``(E,)`` bool.
* ``reset(seed=s)`` seeds env ``e`` with ``s + e`` (a list gives one seed per env);
  ``options={"reset_mask": mask}`` resets only the envs in ``mask``.
* Autoreset (``metadata["autoreset_mode"]``): ``"NextStep"`` (Gymnasium's default) — the
  step after an env ends resets it, ignores its action and returns its first observation
  with reward 0 and ``terminated = truncated = False``; ``"SameStep"`` — an env that ends is
  reset within that step, ``infos["final_obs"]`` (an object array) / ``infos["final_info"]``
  (a dict of arrays) hold its last observation and info, as in Gymnasium's sync mode.
* ``infos`` are arrays over envs, each key with its ``_key`` mask (Gymnasium's layout): the
  single env's keys (:data:`mas_envs.envs.info.INFO_KEYS`: ``time`` and ``diverged``
  ``(E,)``; ``tracking_error``, ``u_commanded``, ``u_applied``, ``gain_fault``,
  ``bias_fault``, ``channel_gain``, ``channel_injection`` and ``links_blocked`` ``(E, N)``;
  ``state``, ``sensor_gain`` and ``sensor_injection`` ``(E, N, m)``) taken from the core's
  arrays, no per-env dicts.

``decision_interval``, ``action_limit`` and scenario overrides are the single env's arguments.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mas_envs.batched import BatchedCore, StepResult
from mas_envs.config.validation import check_action_limit, check_decision_interval
from mas_envs.envs.actions import validate_action_array
from mas_envs.envs.info import batch_info
from mas_envs.presets import make_scenario
from mas_envs.scenario import Scenario

try:  # Gymnasium >= 1.1 names the autoreset modes
    from gymnasium.vector import AutoresetMode
except ImportError:  # pragma: no cover - Gymnasium 1.0 (next-step autoreset only)
    AutoresetMode = None


def _mode(value: Any) -> Any:
    if AutoresetMode is None:
        if value not in (None, "NextStep"):
            raise ValueError(f"autoreset_mode {value!r} needs Gymnasium >= 1.1")
        return "NextStep"
    mode = AutoresetMode(value if value is not None else "NextStep")
    if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError(f"autoreset_mode {mode.value!r} is not supported; NextStep or SameStep")
    return mode


class LeaderFollowerVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` centralised leader-follower envs over one batched core (module docstring)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario = "paper-fault-attack",
        decision_interval: int = 1,
        action_limit: float = 1.0,
        autoreset_mode: Any = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        if render_mode is not None:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported by the vector env; "
                "render a single env (gymnasium.make(..., render_mode='rgb_array'))"
            )
        self.decision_interval = check_decision_interval(decision_interval)
        self.action_limit = check_action_limit(action_limit)
        self.scenario = make_scenario(scenario, **overrides)
        self.core = BatchedCore(self.scenario, num_envs)
        self.num_envs = self.core.n_envs
        self.n_agents = n = self.scenario.n_agents
        d = self.core.obs_dim
        self.observation_layout = dict(self.core.layout)
        self.agent_slices = [slice(i * d, (i + 1) * d) for i in range(n)]
        lim = self.action_limit
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (n * d,), np.float32)
        self.single_action_space = spaces.Box(-lim, lim, (n,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.autoreset_mode = _mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self._next_step = getattr(self.autoreset_mode, "value", self.autoreset_mode) == "NextStep"
        self.render_mode = None
        self._autoreset = np.zeros(self.num_envs, bool)
        self._ready = False

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        E = self.num_envs
        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (E,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array ({E},) with a True")
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + e for e in range(E)]
        else:
            seeds = list(seed)
            if len(seeds) != E:
                raise ValueError(f"got {len(seeds)} seeds for num_envs = {E}; need one per env")
        if seed is not None:
            self._np_random_seed = seeds[0]
        if mask is None:
            obs = self.core.reset(seeds=seeds)
            self._autoreset[:] = False
        else:
            obs = self.core.reset(seeds=[s for s, m in zip(seeds, mask) if m], mask=mask)
            self._autoreset[mask] = False
        self._ready = True
        info = self._info(self.core.initial_result(), mask)
        return self._flat(obs), info

    def step(self, actions):
        if not self._ready:
            raise RuntimeError("step() called before reset(); call envs.reset() first")
        E, N = self.num_envs, self.n_agents
        a = validate_action_array(actions, (E, N), "actions", self.action_limit)
        u = a * self.scenario.u_max
        core = self.core
        next_step = self._next_step
        restart = self._autoreset if next_step and self._autoreset.any() else None
        if restart is not None:  # next-step autoreset: these envs start over and hold still
            first_obs = core.reset(mask=restart)
            first = core.initial_result()
            res = core.step_held(u, self.decision_interval, advance=~restart)
            res.obs[restart] = first_obs[restart]
            for name in ("reward", "terminated", "truncated", "diverged"):
                getattr(res, name)[restart] = 0
            for name in ("time", "state", "tracking_error", "u_commanded", "signals", "gamma"):
                getattr(res, name)[restart] = getattr(first, name)[restart]
        else:
            res = core.step_held(u, self.decision_interval)
        reward = res.reward.mean(axis=1)
        terminated, truncated = res.terminated.copy(), res.truncated.copy()
        done = terminated | truncated
        obs = self._flat(res.obs)
        info = self._info(res)
        if not next_step and done.any():  # same-step autoreset
            final_obs = np.full(E, None, dtype=object)
            for e in np.flatnonzero(done):
                final_obs[e] = obs[e].copy()
            final_info = {}
            for k, v in info.items():
                if not k.startswith("_"):
                    final_info[k] = v.copy()
                    final_info[k][~done] = 0
                    final_info[f"_{k}"] = done.copy()
            obs[done] = self._flat(core.reset(mask=done))[done]
            first = self._info(core.initial_result())
            for k, v in info.items():
                if not k.startswith("_"):
                    v[done] = first[k][done]
            info.update(final_obs=final_obs, _final_obs=done.copy(),
                        final_info=final_info, _final_info=done.copy())  # fmt: skip
        else:
            self._autoreset = done
        return obs, reward, terminated, truncated, info

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, -1).copy()

    def _info(self, res: StepResult, mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The single env's info keys as arrays over envs, each with its ``_key`` mask."""
        info = batch_info(self.core, res)
        present = np.ones(self.num_envs, bool) if mask is None else mask.copy()
        if mask is not None:
            for v in info.values():
                v[~mask] = 0
        for k in list(info):
            info[f"_{k}"] = present.copy()
        return info

    def close_extras(self, **kwargs: Any) -> None:
        pass


def make_vector_env(num_envs: int = 1, **kwargs: Any) -> LeaderFollowerVectorEnv:
    """The vector entry point of ``mas_envs/LeaderFollower-v0`` (``gymnasium.make_vec``)."""
    return LeaderFollowerVectorEnv(num_envs=num_envs, **kwargs)
