"""The policy interface shared by analytic controllers and learned policies.

A policy maps observations to normalised actions in [-1, 1] (``u = a·u_max``). It reads
observations only through the published layout (``obs_field(obs, "x_measured")``) and the
scenario's public constants (time steps, ``u_max``, graph weights) — never the true state or
the true fault values (docs/model.md §6: controllers act on the measured signals only). Three call forms:

* ``act({agent: obs}) -> {agent: action}`` — the PettingZoo ParallelEnv (one env);
* ``act_batch(obs (E, N, D)) -> actions (E, N)`` — the batched core, E envs at once;
* ``predict(obs, state=None, episode_start=None, deterministic=True)`` — SB3's signature,
  for the Gymnasium view (``(N·D,)`` or ``(B, N·D)``) or per-follower slots (``(E·N, D)``).

Stateful (adaptive) policies hold their state per env and per follower; ``reset(mask)``
clears the envs in ``mask``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mas_envs.core.observation import observation_field


class PolicyOutputError(ValueError):
    """A policy returned actions of the wrong shape, NaN/inf or outside [-1, 1]: the policy is
    broken (not the scenario), so a comparison stops instead of skipping it."""


class Policy:
    """Base class. Subclasses implement :meth:`_control` (and :meth:`_reset_state`).

    ``decision_interval`` k: the policy is asked every k control steps and its action is held
    in between; ``dt`` (the step of its adaptive laws and filters) is then ``k·control_dt``.
    """

    name = "policy"
    decision_interval = 1

    def __init__(self, layout: dict[str, slice], scenario: Any, n_envs: int = 1):
        self.layout = dict(layout)
        self.scenario = scenario
        self.n_agents = scenario.n_agents
        self.m = scenario.order
        self.dt = scenario.control_dt
        self.u_max = scenario.u_max
        self.obs_dim = max(s.stop for s in self.layout.values())
        self.agents = [f"follower_{i}" for i in range(1, self.n_agents + 1)]
        self.n_envs = 0
        self._resize(n_envs)

    # -------------------------------------------------------------- state
    def _resize(self, n_envs: int) -> None:
        self.n_envs = int(n_envs)
        self._fresh = np.ones(self.n_envs, bool)  # envs whose next call is the first
        self._alloc(self.n_envs)

    def _alloc(self, n_envs: int) -> None:
        """Allocate per-env state arrays (stateless policies: nothing)."""

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the adaptive state of the envs in ``mask`` (default: all)."""
        sel = np.ones(self.n_envs, bool) if mask is None else np.asarray(mask, bool)
        self._fresh |= sel
        self._reset_state(sel)

    def _reset_state(self, mask: np.ndarray) -> None:
        pass

    # -------------------------------------------------------------- helpers
    def obs_field(self, obs: np.ndarray, name: str) -> np.ndarray:
        """``obs[..., layout[name]]`` as float64 (a fresh array unless ``obs`` is float64)."""
        return observation_field(obs, self.layout, name).astype(np.float64, copy=False)

    def neighbour_terms(self, obs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Graph mode: ``(Σ_j a_ij x̄_jk, Σ_j a_ij, b_i)``, each ``(E, N)``, from what follower i
        received (``k``: the state index, 0-based), read from either observation layout
        (``dense``: the per-follower slots; ``local``: in-degree × neighbour mean)."""
        b = self.obs_field(obs, "leader_weight")[..., 0]
        if "neighbour_mean" in self.layout:  # the local layout
            deg = self.obs_field(obs, "in_degree")[..., 0]
            return deg * self.obs_field(obs, "neighbour_mean")[..., k], deg, b
        a = self.obs_field(obs, "neighbour_weights")  # (E, N, N)
        neigh = self.obs_field(obs, "neighbour_states").reshape(*a.shape, -1)
        return (a * neigh[..., k]).sum(-1), a.sum(-1), b

    def _control(self, obs: np.ndarray) -> np.ndarray:
        """Commanded inputs ``u`` ``(E, N)`` in physical units from ``obs`` ``(E, N, D)``."""
        raise NotImplementedError

    def _act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions ``clip(u / u_max, -1, 1)`` ``(E, N)`` from ``obs`` (controllers
        with a compiled law override this to skip the physical-unit round trip)."""
        return np.clip(self._control(obs) / self.u_max, -1.0, 1.0)

    # -------------------------------------------------------------- call forms
    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """``(E, N, D)`` observations -> ``(E, N)`` normalised actions."""
        obs = np.asarray(obs)
        shape = obs.shape
        if len(shape) != 3 or shape[1] != self.n_agents or shape[2] != self.obs_dim:
            raise ValueError(
                f"{self.name}: observations have shape {obs.shape}; expected "
                f"(n_envs, {self.n_agents}, {self.obs_dim})"
            )
        if shape[0] != self.n_envs:
            self._resize(shape[0])
        a = self._act(obs)
        self._fresh.fill(False)
        return a

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """ParallelEnv form: ``{agent: obs}`` for every follower -> ``{agent: action (1,)}``."""
        missing = [a for a in self.agents if a not in observations]
        if missing:
            raise KeyError(f"{self.name}: observations missing for {missing}")
        obs = np.stack([observations[a] for a in self.agents])[None]
        a = self.act_batch(obs)[0].astype(np.float32)
        return {agent: a[i : i + 1] for i, agent in enumerate(self.agents)}

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3 signature. ``(N·D,)`` / ``(B, N·D)`` (centralised Gymnasium view) -> actions
        ``(N,)`` / ``(B, N)``; ``(E·N, D)`` (per-follower slots) -> ``(E·N, 1)``.
        ``episode_start`` (per row) resets the envs whose episode begins."""
        obs = np.asarray(observation, dtype=np.float32)
        nd = self.n_agents * self.obs_dim
        single = obs.ndim == 1
        if single and obs.shape[0] == nd:
            batch, slots = obs.reshape(1, self.n_agents, self.obs_dim), False
        elif obs.ndim == 2 and obs.shape[1] == nd:
            batch, slots = obs.reshape(-1, self.n_agents, self.obs_dim), False
        elif obs.ndim == 2 and obs.shape[1] == self.obs_dim and obs.shape[0] % self.n_agents == 0:
            batch, slots = obs.reshape(-1, self.n_agents, self.obs_dim), True
        else:
            raise ValueError(
                f"{self.name}.predict: observation shape {obs.shape} fits neither the "
                f"centralised view ({nd},) / (B, {nd}) nor per-follower slots (E*{self.n_agents}, "
                f"{self.obs_dim})"
            )
        if batch.shape[0] != self.n_envs:
            self._resize(batch.shape[0])
        if episode_start is not None:
            start = np.asarray(episode_start, bool).reshape(-1)
            if slots:
                start = start.reshape(-1, self.n_agents).any(axis=1)
            if start.any():
                self.reset(start)
        a = self.act_batch(batch).astype(np.float32)
        if slots:
            return a.reshape(-1, 1), state
        return (a[0] if single else a), state

    # -------------------------------------------------------------- inspection
    @property
    def estimates(self) -> dict[str, np.ndarray]:
        """Adaptive estimates after the last call (copies), for plots."""
        return {}


class StateRowPolicy(Policy):
    """A compiled controller whose per-follower state lives in one row of ``_S`` (E, N, W);
    ``_cols`` maps names to columns (``"act"`` last: the normalised action), the public arrays
    are views of it (:func:`controllers._kernels.state_property`) and ``_step(obs)`` advances
    the law in place. ``rho_hat`` starts (and resets) at 1."""

    _cols: dict
    #: the state rows :attr:`estimates` reports (for plots)
    _estimate_names: tuple[str, ...] = ()

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        """The adaptive estimates after the last call, for plots: views of one copy of the
        state rows (an evaluation records them every control step; one copy, not one per
        estimate)."""
        rows = self._S.copy()
        return {name: rows[..., self._cols[name]] for name in self._estimate_names}

    def _alloc(self, n_envs: int) -> None:
        self._S = np.zeros((n_envs, self.n_agents, self._cols["act"] + 1))
        self._S[..., self._cols["rho_hat"]] = 1.0

    def _reset_state(self, mask: np.ndarray) -> None:
        self._S[mask] = 0.0
        self._S[mask, :, self._cols["rho_hat"]] = 1.0

    def _view(self, name: str) -> np.ndarray:
        return self._S[..., self._cols[name]]

    def _step(self, obs: np.ndarray) -> None:
        raise NotImplementedError

    def _act(self, obs: np.ndarray) -> np.ndarray:
        self._step(obs)
        return self._S[..., self._cols["act"]].copy()

    def _control(self, obs: np.ndarray) -> np.ndarray:
        self._step(obs)
        return self.u_last.copy()


class DecisionStepScenario:
    """A scenario seen by a policy that decides every ``k`` control steps: every attribute is
    the scenario's, except ``control_dt``, which is ``k·control_dt`` (the policy's own step)."""

    def __init__(self, scenario: Any, k: int):
        self.scenario = scenario
        self.decision_interval = k
        self.control_dt = scenario.control_dt * k

    def __getattr__(self, name: str) -> Any:
        return getattr(self.scenario, name)


def make_from_env(
    cls, env: Any, n_envs: int | None = None, decision_interval: int = 1, **gains: Any
):
    """Build policy class ``cls`` for ``env`` (ParallelEnv, Gymnasium env, BatchedCore or a
    wrapper of one) reading its layout and scenario; ``decision_interval`` k makes it a policy
    that is asked every k control steps (its laws step by ``k·control_dt``)."""
    from mas_envs.config.validation import check_decision_interval

    k = check_decision_interval(decision_interval)
    target = getattr(env, "unwrapped", env)
    layout = getattr(target, "observation_layout", None) or getattr(target, "layout", None)
    if layout is None and hasattr(target, "core"):
        layout = target.core.layout
    scenario = getattr(target, "scenario", None)
    if layout is None or scenario is None:
        raise TypeError(
            f"cannot build a controller for {type(env).__name__}: it has no observation_layout "
            "and scenario (pass a mas_envs ParallelEnv, Gymnasium env or BatchedCore)"
        )
    if n_envs is None:
        n_envs = getattr(target, "n_envs", 1)
    if k == 1:
        return cls(layout, scenario, n_envs=n_envs, **gains)
    pol = cls(layout, DecisionStepScenario(scenario, k), n_envs=n_envs, **gains)
    pol.decision_interval = k
    return pol
