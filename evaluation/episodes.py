"""Running episodes, one way for every evaluation: :func:`start_episodes` builds a policy for
a batched core and resets both, :func:`drive` steps them, :class:`Recorder` keeps what the
evaluation needs (a rollout everything, a sweep chunk what its metrics read) and
:class:`DivergenceMask` what stays finite after a divergence."""

from __future__ import annotations

from typing import Any

import numpy as np

from mas_envs.batched import FAULT_SIGNALS, SIGNALS, BatchedCore


def start_episodes(
    policy: Any, core: BatchedCore, seeds: list[int], decision_interval: int | None = None,
    **gains: Any,
) -> tuple[Any, int, np.ndarray]:  # fmt: skip
    """Build ``policy`` for ``core`` and reset both: ``(policy, k_hold, obs)`` with ``k_hold``
    the control steps per decision (a policy object must decide at ``decision_interval`` when
    one is given)."""
    pol = build_policy(policy, core, decision_interval, **gains)
    k_hold = int(getattr(pol, "decision_interval", 1))
    if decision_interval is not None and k_hold != decision_interval:
        raise ValueError(
            f"policy {getattr(pol, 'name', pol)!r} decides every {k_hold} control steps; "
            f"decision_interval = {decision_interval} would evaluate it at another rate"
        )
    obs = core.reset(seeds=seeds)
    if hasattr(pol, "reset"):
        pol.reset()
    return pol, k_hold, obs


def drive(pol: Any, core: BatchedCore, obs: np.ndarray, k_hold: int, n_steps: int):
    """Run ``pol`` on ``core`` (just reset, observations ``obs``): yields ``(k, StepResult)``
    for control steps ``k = 0 … n_steps-1``, stopping early once every env has diverged.

    The policy is asked every ``k_hold`` control steps and its action held in between; actions
    pass through float32 exactly as on the env's ``Box(-1, 1, (1,), float32)``, so env ``e``
    reset with seed ``s`` reproduces a step-by-step ParallelEnv run reset with ``s`` bit for
    bit. Every evaluation (rollout, compare, sweep) steps through here.
    """
    n_env, n_agents, u_max = core.n_envs, core.n_agents, core.scenario.u_max
    for k in range(n_steps):
        if k % k_hold == 0:  # a decision; held for k_hold control steps
            a = np.asarray(pol.act_batch(obs), dtype=np.float32).astype(float)
            a = a.reshape(n_env, n_agents)
        res = core.step(a * u_max)
        obs = res.obs
        yield k, res
        if res.diverged.all():
            return


class DivergenceMask:
    """Which envs' records stay finite: an env that diverges in step ``k`` keeps that step's
    (out-of-bounds) state, later samples are NaN; ``step`` ``(E,)`` the step count at
    divergence (-1: never)."""

    def __init__(self, n_env: int):
        self.alive = np.ones(n_env, bool)
        self.step = np.full(n_env, -1)

    def update(self, res, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(keep_state, alive)`` masks after step ``k`` (``res`` its StepResult)."""
        if not res.diverged.any():
            return self.alive, self.alive
        newly = res.diverged & self.alive
        self.step[newly] = k + 1
        self.alive = self.alive & ~res.diverged
        return self.alive | newly, self.alive


def build_policy(policy: Any, core: BatchedCore, decision_interval: int | None, **gains: Any):
    if isinstance(policy, str):
        import controllers

        return controllers.make(
            policy, core, n_envs=core.n_envs, decision_interval=decision_interval or 1, **gains
        )
    if gains:
        raise ValueError("gains can only be given with a controller name")
    if hasattr(policy, "act_batch"):
        if hasattr(policy, "bind"):
            policy.bind(core)
        return policy
    if callable(policy):
        return policy(core.scenario, core.n_envs)
    raise TypeError(
        f"policy must be a controller name, a policy object or a factory, got {policy!r}"
    )


class Recorder:
    """The trajectories of a batch of episodes as :func:`drive` runs them, time last.

    Always: ``output`` y_i ``(E, N, T+1)`` (NaN after a divergence) and ``u_commanded`` /
    ``u_applied`` ``(E, N, T)`` — what the metrics read. With ``full``: also ``state``
    ``(E, N, m, T+1)``, ``x_measured`` (same shape), ``sensor_gain`` Γ ``(E, N, m, T+1)``,
    ``reward`` ``(E, N, T)``, the :data:`~mas_envs.batched.FAULT_SIGNALS` ``(E, N, 4, T)``
    and the policy's ``estimates`` (name -> ``(E, N, ..., T)``). Samples after every env
    diverged keep their fill (NaN for states and estimates, 0 for the rest).
    """

    def __init__(self, core: BatchedCore, obs: np.ndarray, n_steps: int, full: bool = True):
        E, N, m, T = core.n_envs, core.n_agents, core.m, n_steps
        self.full, self.n_steps = full, T
        self.divergence = DivergenceMask(E)
        self.output = np.full((E, N, T + 1), np.nan)
        self.output[..., 0] = core.x[..., 0]
        self.u_commanded, self.u_applied = np.zeros((E, N, T)), np.zeros((E, N, T))
        if not full:
            return
        self._xs = core.layout["x_measured"]
        self._sig_cols = [SIGNALS[name] for name in FAULT_SIGNALS]
        self.state = np.full((E, N, m, T + 1), np.nan)
        self.state[..., 0] = core.x
        self.x_measured = np.full((E, N, m, T + 1), np.nan)
        self.x_measured[..., 0] = obs[..., self._xs].astype(float)
        self.sensor_gain = np.zeros((E, N, m, T + 1))
        self.sensor_gain[..., 0] = core.measured()[1]
        self.reward = np.zeros((E, N, T))
        self.fault_signals = np.zeros((E, N, len(FAULT_SIGNALS), T))
        self.estimates: dict[str, np.ndarray] = {}

    def add(self, k: int, res: Any, estimates: dict[str, np.ndarray] | None = None) -> None:
        """Record control step ``k`` (``res`` its StepResult; ``estimates`` the policy's)."""
        self.u_commanded[..., k] = res.u_commanded
        self.u_applied[..., k] = res.u_applied
        keep, alive = self.divergence.update(res, k)
        self.output[..., k + 1] = np.where(keep[:, None], res.state[..., 0], np.nan)
        if not self.full:
            return
        self.state[..., k + 1] = np.where(keep[:, None, None], res.state, np.nan)
        obs_x = res.obs[..., self._xs].astype(float)
        self.x_measured[..., k + 1] = np.where(alive[:, None, None], obs_x, np.nan)
        self.sensor_gain[..., k + 1] = res.gamma
        self.reward[..., k] = res.reward
        self.fault_signals[..., k] = res.signals[..., self._sig_cols]
        for key, val in (estimates or {}).items():
            if key not in self.estimates:
                self.estimates[key] = np.full(np.shape(val) + (self.n_steps,), np.nan)
            self.estimates[key][..., k] = val
