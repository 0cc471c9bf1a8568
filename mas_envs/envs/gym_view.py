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
from mas_envs.envs.info import step_info
from mas_envs.envs.render import TrajectoryRecorder, check_render_mode, render_episode
from mas_envs.presets import make_scenario
from mas_envs.scenario import Scenario


class LeaderFollowerEnv(gym.Env):
    """Leader-follower tracking under actuator faults and cyber attacks, one centralised agent
    commanding every follower (docs/model.md); the same core as
    :class:`~mas_envs.envs.parallel.LeaderFollowerParallelEnv`.

    ## Description
    ``N`` nonlinear followers in strict-feedback form (eq. 2.1; paper example eq. 5.1:
    ``ẋ_i1 = x_i2 + x_i1 sin(3x_i1)``, ``ẋ_i2 = x_i2 cos(x_i2) + u_i^applied``) must track the
    leader ``y_r(t)`` (paper: ``0.5 cos(0.5 t)``) while their actuators suffer gain and bias
    faults (``u^applied = ρ(x,t)·(d·u + Ω) + ζ(t)``) and an attacker deceives sensors,
    tampers with the control channel or jams links (DoS). One control step is ``control_dt``
    (default 0.01 s) integrated with ``control_dt/sim_dt`` substeps of ``integrator`` (default one
    sixth-order ``rk6`` step). Made by
    ``gymnasium.make("mas_envs/LeaderFollower-v0", scenario=...)`` after ``import mas_envs``.

    ## Action space
    ``Box(-1, 1, (N,), float32)``: ``a_i`` is follower i's normalised command, ``u_i =
    a_i·u_max`` (default ``u_max = 50``). Finite out-of-range values are clipped; NaN/inf and a
    wrong shape raise and leave the env unchanged. ``action_limit=s`` (0 < s <= 1, default 1)
    makes it ``Box(-s, s)``: ``|u_i| <= s·u_max``, actions clipped to ``±s`` (docs/model.md §2).

    ## Observation space
    ``Box(-inf, inf, (N·D,), float32)``: the per-follower observations of the parallel env
    concatenated in follower order (``agent_slices[i]`` is follower i's block). Within a
    block, ``observation_layout`` (name -> slice) gives the fields; global mode (D = 2m + 4;
    m = 2 gives 8):

    | index      | name            | meaning                                          | unit  |
    |------------|-----------------|--------------------------------------------------|-------|
    | 0          | time            | time after the step                              | s     |
    | 1..m       | x_measured      | measured (possibly deceived) x̄_i1..x̄_im         | state |
    | m+1..2m+1  | ref             | received y_r, ẏ_r, …, y_r^(m)                    |       |
    | 2m+2       | error_measured  | x̄_i1 - y_r (graph mode: ε_i, eq. 3.1)           |       |
    | 2m+3       | u_prev          | previous command / u_max                         | -     |

    Graph mode appends ``neighbour_states``, ``neighbour_weights``, ``leader_weight`` and
    ``link_fresh`` to every block, as in the parallel env. The observation never contains the
    true state or fault values; those are in ``info`` (for evaluation only).

    ## Rewards
    The mean over followers of the parallel env's per-follower rewards (docs/model.md §10:
    tracking error, effort and effort-rate costs; on divergence each follower pays what the
    rest of the episode could cost at most, so crashing never pays).

    ## Starting state
    Paper presets: x(0) = (0.8, 0), (-0.6, 0), (0.3, 0), (-1, 0); with ``random_init``
    uniform x_1 ∈ [-1, 1], x_2 ∈ [-0.5, 0.5]. Random fault/attack parameters (``randomize``)
    are drawn at reset from the generator ``reset(seed=)`` seeds.

    ## Decision interval
    ``decision_interval=k`` (default 1, also ``gymnasium.make(..., decision_interval=k)``):
    one ``step()`` holds the action for ``k`` control steps (one decision per
    ``k·control_dt``) and returns the summed reward; an episode that ends inside the hold ends
    there. ``info`` describes the last control step.

    ## Episode end
    ``terminated`` when any state leaves ``[-x_limit, x_limit]`` (default 20) or is not
    finite (``info["diverged"]``); ``truncated`` at ``duration`` (default 20 s = 2000 steps).
    Observations stay finite. ``step()`` before ``reset()`` or after the end raises.

    ## Info
    The keys of :data:`mas_envs.envs.info.INFO_KEYS`, the parallel env's: ``time`` (float)
    and ``diverged`` (bool) for the env, and arrays over followers: ``state`` (N, m),
    ``tracking_error`` (N,), ``u_commanded``, ``u_applied``, ``gain_fault`` ρ_i,
    ``bias_fault`` ζ_i, ``channel_gain`` d_i, ``channel_injection`` Ω_i (each (N,)),
    ``sensor_gain`` Γ_i (N, m), ``sensor_injection`` a_i (N, m), ``links_blocked`` (N,: the
    links the DoS attack holds stale). ``reset()`` returns the same keys.

    ## Arguments
    ``scenario``: a preset name (``mas_envs.list_scenarios()``), a YAML path or a
    :class:`~mas_envs.Scenario`; ``render_mode``: ``None`` or ``"rgb_array"``;
    ``decision_interval``: control steps per ``step()`` (integer >= 1); ``action_limit``: the
    action bound as a fraction of ``u_max`` (default 1); ``**overrides``: scenario fields
    (``make_scenario``).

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
        return obs[0].reshape(-1).copy(), step_info(
            core, core.initial_result()
        )  # step()'s keys too

    def step(self, action):
        if not self._ready:
            raise RuntimeError("step() called before reset(); call env.reset() first")
        if self._done:
            raise RuntimeError(
                "step() called after the episode ended (terminated or truncated); call env.reset()"
            )
        a = validate_action_array(action, (self.scenario.n_agents,), limit=self.action_limit)
        res = self.core.step_held(a[None] * self.scenario.u_max, self.decision_interval)
        info = step_info(self.core, res)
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

    def render(self, mode: str | None = None):
        """The episode so far as an RGB array (``render_mode="rgb_array"``)."""
        return render_episode(self, mode)
