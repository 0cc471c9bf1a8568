"""PettingZoo ParallelEnv over the batched core with one env (E = 1)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mas_envs.batched import BatchedCore, StepResult
from mas_envs.config.validation import check_action_limit, check_decision_interval
from mas_envs.envs.actions import validate_action_dict
from mas_envs.envs.info import agent_infos
from mas_envs.envs.render import TrajectoryRecorder, check_render_mode, render_episode
from mas_envs.presets import make_scenario
from mas_envs.scenario import Scenario


class LeaderFollowerParallelEnv(ParallelEnv):
    """Leader-follower tracking under actuator faults and cyber attacks (docs/model.md).

    ## Description
    ``N`` nonlinear followers in strict-feedback form (eq. 2.1; paper example eq. 5.1:
    ``ẋ_i1 = x_i2 + x_i1 sin(3x_i1)``, ``ẋ_i2 = x_i2 cos(x_i2) + u_i^applied``) must track the
    leader ``y_r(t)`` (paper: ``0.5 cos(0.5 t)``) while their actuators suffer gain and bias
    faults (``u^applied = ρ(x,t)·(d·u + Ω) + ζ(t)``) and an attacker deceives sensors,
    tampers with the control channel or jams links (DoS). One control step is ``control_dt``
    (default 0.01 s) integrated with ``control_dt/sim_dt`` substeps of ``integrator`` (default one
    sixth-order ``rk6`` step).

    ## Agents
    ``follower_1 … follower_N`` (``possible_agents``), all acting simultaneously.

    ## Action space
    ``Box(-1, 1, (1,), float32)`` per agent; the commanded input is ``u_i = a_i·u_max``
    (default ``u_max = 50``). Finite actions outside [-1, 1] are clipped; NaN/inf, a wrong
    shape, a missing or unknown agent raise and leave the env unchanged. ``action_limit=s``
    (0 < s <= 1, default 1) makes it ``Box(-s, s)``: ``|u_i| <= s·u_max``, actions clipped to
    ``±s`` (docs/model.md §2).

    ## Observation space
    ``Box(-inf, inf, (D,), float32)``; the layout is ``env.observation_layout`` (name ->
    slice). Global mode (D = 2m + 4; m = 2 gives 8):

    | index      | name            | meaning                                          | unit  |
    |------------|-----------------|--------------------------------------------------|-------|
    | 0          | time            | time after the step                              | s     |
    | 1..m       | x_measured      | measured (possibly deceived) x̄_i1..x̄_im         | state |
    | m+1..2m+1  | ref             | received y_r, ẏ_r, …, y_r^(m)                    |       |
    | 2m+2       | error_measured  | x̄_i1 - y_r (graph mode: ε_i, eq. 3.1)           |       |
    | 2m+3       | u_prev          | previous command / u_max                         | -     |

    Graph mode appends ``neighbour_states`` (N·m received x̄_j, 0 for followers never heard
    since the reset), ``neighbour_weights`` (a_ij) and ``leader_weight`` (b_i) of the graph in
    force (docs/model.md §5.2), and ``link_fresh`` (N+1 flags, leader first; 0 while a link is
    under DoS or absent from the graph in force, and the value is held). The observation never
    contains the true state or fault values; those are in ``info`` (for evaluation only).

    ## Rewards
    ``r_i = -Δ·(w_e·min(e_i², e_cap²) + w_u·(u_i/u_max)² + w_du·(Δu_i/u_max)²)`` on the true
    error ``e_i = y_i - y_r``; in the step an env diverges also ``-(P + Δ·n_left·c_max)``, the
    most the rest of the episode could cost (docs/model.md §10). Weights in the scenario's
    ``reward`` section (defaults w_e = 1, w_u = 0.01, w_du = 0.5, e_cap = 5, P = 10; optional
    team averaging).

    ## Starting state
    Paper presets: x(0) = (0.8, 0), (-0.6, 0), (0.3, 0), (-1, 0); with ``random_init``
    uniform x_1 ∈ [-1, 1], x_2 ∈ [-0.5, 0.5]. Random fault/attack parameters (``randomize``)
    are drawn at reset from the seeded generator.

    ## Decision interval
    ``decision_interval=k`` (default 1): one ``step()`` holds the actions for ``k`` control
    steps (one decision per ``k·control_dt``) and returns the rewards summed over them; an
    episode that ends inside the hold ends there. ``info`` describes the last control step.

    ## Episode end
    Truncation at ``duration`` (default 20 s = 2000 steps). Termination of every agent when
    any state leaves ``[-x_limit, x_limit]`` (default 20) or is not finite
    (``info["diverged"]``). Observations stay finite.

    ## Info (per agent)
    ``time``, ``state`` (true x_i), ``tracking_error`` (true y_i - y_r), ``u_commanded``,
    ``u_applied`` (at the step start), ``diverged``, ``gain_fault`` ρ_i, ``bias_fault`` ζ_i,
    ``channel_gain`` d_i, ``channel_injection`` Ω_i, ``sensor_gain`` Γ_i (per state),
    ``sensor_injection`` a_i (per state), ``links_blocked`` (DoS count) — the keys of
    :data:`mas_envs.envs.info.INFO_KEYS`, the Gymnasium view's too.
    ``lean_info=True`` returns an empty info dict per agent instead (TorchRL's
    ``PettingZooWrapper`` turns every info key of every agent into a tensor each step, which
    dominates its step time); the step's arrays stay available as ``env.last_result``
    (a :class:`~mas_envs.batched.StepResult`).

    ## Arguments
    ``scenario``: a preset name (``mas_envs.list_scenarios()``), a YAML path or a
    :class:`~mas_envs.Scenario`; ``render_mode``: ``None`` or ``"rgb_array"``;
    ``decision_interval``: control steps per ``step()`` (integer >= 1); ``action_limit``: the
    action bound as a fraction of ``u_max`` (default 1); ``lean_info``: empty per-agent infos
    (default False, the full infos above); ``**overrides``:
    scenario fields (``make_scenario``).

    ## Version history
    * v0: initial release.
    """

    metadata = {
        "name": "leader_follower_v0",
        "render_modes": ["rgb_array"],
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self,
        scenario: str | Scenario = "paper-fault-attack",
        render_mode: str | None = None,
        decision_interval: int = 1,
        action_limit: float = 1.0,
        lean_info: bool = False,
        **overrides: Any,
    ):
        self.render_mode = check_render_mode(render_mode)
        self.decision_interval = check_decision_interval(decision_interval)
        self.action_limit = check_action_limit(action_limit)
        self.lean_info = bool(lean_info)
        self.scenario = make_scenario(scenario, **overrides)
        self.core = BatchedCore(self.scenario, 1)
        self.possible_agents = self.scenario.agents
        self.agents: list[str] = []
        self.observation_layout = dict(self.core.layout)
        obs_dim = self.core.obs_dim
        self._obs_space = {
            a: spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32) for a in self.possible_agents
        }
        lim = self.action_limit
        self._act_space = {a: spaces.Box(-lim, lim, (1,), np.float32) for a in self.possible_agents}
        n, m = self.scenario.n_agents, self.scenario.order
        self.state_space = spaces.Box(-np.inf, np.inf, (n * m + m + 2,), np.float64)
        self._recorder = TrajectoryRecorder()
        self._last: StepResult | None = None
        self._reset_done = False

    # ------------------------------------------------------------------ spaces
    # the same object on every call (PettingZoo's rule) comes from the dicts built once in
    # __init__; no functools.cache, which would keep every env ever built alive
    def observation_space(self, agent: str) -> spaces.Box:
        return self._space(self._obs_space, agent)

    def action_space(self, agent: str) -> spaces.Box:
        return self._space(self._act_space, agent)

    def _space(self, table: dict, agent: str) -> spaces.Box:
        if agent not in table:
            raise KeyError(f"unknown agent {agent!r}; agents: {self.possible_agents}")
        return table[agent]

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.core.reset(seeds=[seed])
        self.agents = list(self.possible_agents)
        self._reset_done = True
        self._last = None
        self._recorder.clear()
        if self.render_mode is not None:
            self._record(None)
        if self.lean_info:
            return self._split(obs[0]), {a: {} for a in self.agents}
        return self._split(obs[0]), self._reset_infos()

    @property
    def last_result(self) -> StepResult | None:
        """The core's arrays of the last ``step()`` (None before the first step of an episode)."""
        return self._last

    def step(self, actions: dict[str, Any]):
        if not self._reset_done:
            raise RuntimeError("step() called before reset(); call env.reset() first")
        if not self.agents:
            raise RuntimeError("the episode is over (no live agents); call env.reset()")
        a = validate_action_dict(actions, self.agents, self.action_limit)
        res = self.core.step_held((a * self.scenario.u_max)[None, :], self.decision_interval)
        self._last = res
        done_all = bool(res.terminated[0] or res.truncated[0])
        agents = self.agents
        obs = self._split(res.obs[0])
        rewards = dict(zip(agents, res.reward[0].tolist()))
        term = dict.fromkeys(agents, bool(res.terminated[0]))
        trunc = dict.fromkeys(agents, bool(res.truncated[0]))
        infos = {a: {} for a in agents} if self.lean_info else self._infos(res)
        if self.render_mode is not None:
            self._record(res)
        if done_all:
            self.agents = []
        return obs, rewards, term, trunc, infos

    def _split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return dict(zip(self.possible_agents, obs.copy()))  # the caller's to mutate

    def _infos(self, res: StepResult) -> dict[str, dict]:
        return dict(zip(self.agents, agent_infos(self.core, res)))

    def _reset_infos(self) -> dict[str, dict]:
        """The same keys as every step's info (clients such as TorchRL build their specs from
        the reset), at t = 0 with no command yet: u_commanded = 0, and the fault and attack
        signals the actuator would apply to it."""
        return self._infos(self.core.initial_result())

    def state(self) -> np.ndarray:
        """The global state ``[x_11..x_Nm, t, y_r, ẏ_r, …, y_r^(m)]`` (``state_space``,
        ``N·m + m + 2`` values): the true x of every follower row-major, the time, the leader's
        signal and its first m derivatives."""
        if not self._reset_done:
            raise RuntimeError("state() called before reset()")
        core = self.core
        return np.concatenate([core.x[0].ravel(), core.time, core.reference()[0]]).astype(
            np.float64
        )

    def _record(self, res: StepResult | None) -> None:
        core = self.core
        u = None if res is None else res.u_applied[0]
        self._recorder.add(core.time[0], core.reference()[0, 0], core.x[0, :, 0], u)

    def render(self, mode: str | None = None):
        """The episode so far as an RGB array (``render_mode="rgb_array"``)."""
        return render_episode(self, mode)

    def close(self) -> None:
        pass


def parallel_env(
    scenario: str | Scenario = "paper-fault-attack",
    render_mode: str | None = None,
    decision_interval: int = 1,
    lean_info: bool = False,
    **overrides: Any,
) -> LeaderFollowerParallelEnv:
    """The PettingZoo parallel env (see :class:`LeaderFollowerParallelEnv`)."""
    return LeaderFollowerParallelEnv(
        scenario, render_mode=render_mode, decision_interval=decision_interval,
        lean_info=lean_info, **overrides,
    )  # fmt: skip
