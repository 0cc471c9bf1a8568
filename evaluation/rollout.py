"""One rollout function for every policy: analytic or learned, batched over seeds.

:func:`rollout` runs a policy on a scenario for a list of seeds at once on the batched core
(env ``e`` reset with ``seeds[e]``, so each seed's trajectory is the one a step-by-step
ParallelEnv run reset with that seed produces) and records, per seed, the true states and
errors, the commanded and applied inputs, the fault and attack signals, the measured states
and the controller's estimates. :class:`Rollout` saves to and loads from ``.npz``.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs import BatchedCore, Scenario, make_scenario
from mas_envs.batched import FAULT_SIGNALS, SIGNALS
from mas_envs.config.validation import check_decision_interval
from mas_envs.files import atomic_write

#: recorded fault / attack signals over each step: name -> column of StepResult.signals


@dataclass
class Rollout:
    """Recorded trajectories of ``S`` seeds, ``N`` followers, ``T`` control steps.

    Sample grids: ``t`` ``(T+1,)`` = 0, Δ, …, T·Δ for states, errors and measurements;
    inputs and fault/attack signals are held over ``[t_k, t_{k+1})`` and have ``T`` samples
    on ``t[:-1]``. After a seed diverges its errors and states are NaN (metrics: inf).
    """

    scenario: dict[str, Any]
    policy: str
    seeds: np.ndarray
    t: np.ndarray
    y_r: np.ndarray  # (T+1,)
    state: np.ndarray  # (S, N, m, T+1)
    error: np.ndarray  # (S, N, T+1)
    x_measured: np.ndarray  # (S, N, m, T+1)
    u_commanded: np.ndarray  # (S, N, T)
    u_applied: np.ndarray  # (S, N, T)
    signals: dict[str, np.ndarray]  # name -> (S, N, T); plus sensor_gain (S, N, m, T+1)
    estimates: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (S, N, ..., T)
    diverged: np.ndarray = None  # (S,) bool
    diverged_step: np.ndarray = None  # (S,) int, -1 if never
    reward: np.ndarray = None  # (S, N, T)

    @property
    def control_dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def output(self) -> np.ndarray:
        """``y_i = x_i1`` ``(S, N, T+1)``."""
        return self.state[:, :, 0]

    def metrics(self, delta: float = 0.1, t_ss: float = 10.0) -> dict[str, np.ndarray]:
        """docs/model.md §7 metrics per seed (and per follower), :func:`evaluation.metrics.compute_all`."""
        from evaluation.metrics import compute_all

        return compute_all(
            self.t, self.error, self.output, self.u_commanded, self.u_applied,
            diverged=self.diverged, delta=delta, t_ss=t_ss, t_u=self.t[:-1], dt=self.control_dt,
        )  # fmt: skip

    # ------------------------------------------------------------------ io
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        arrays = {
            "seeds": self.seeds, "t": self.t, "y_r": self.y_r, "state": self.state,
            "error": self.error, "x_measured": self.x_measured, "u_commanded": self.u_commanded,
            "u_applied": self.u_applied, "diverged": self.diverged,
            "diverged_step": self.diverged_step, "reward": self.reward,
        }  # fmt: skip
        arrays.update({f"signal__{k}": v for k, v in self.signals.items()})
        arrays.update({f"estimate__{k}": v for k, v in self.estimates.items()})
        meta = json.dumps(
            {"format": "mas-envs-rollout/1", "scenario": self.scenario, "policy": self.policy}
        )
        # atomic: an interrupted save never leaves a half-written run
        return atomic_write(
            path, lambda p: np.savez_compressed(p, __meta__=np.array(meta), **arrays)
        )

    @classmethod
    def load(cls, path: str | Path) -> Rollout:
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["__meta__"]))
                data = {k: z[k] for k in z.files if k != "__meta__"}
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise ValueError(f"{path}: cannot read a mas-envs rollout ({exc})") from exc
        if meta.get("format") != "mas-envs-rollout/1":
            raise ValueError(f"{path}: not a mas-envs rollout (format {meta.get('format')!r})")
        signals = {k[8:]: data.pop(k) for k in list(data) if k.startswith("signal__")}
        estimates = {k[10:]: data.pop(k) for k in list(data) if k.startswith("estimate__")}
        return cls(
            scenario=meta["scenario"],
            policy=meta["policy"],
            signals=signals,
            estimates=estimates,
            **data,
        )


def rollout(
    policy: Any,
    scenario: str | Scenario,
    seeds: list[int] | int = 10,
    record_estimates: bool = True,
    progress: Any = None,
    decision_interval: int | None = None,
    **gains: Any,
) -> Rollout:
    """Run ``policy`` on ``scenario`` for ``seeds`` (a list, or K meaning 0…K-1).

    ``policy`` is a controller name (``controllers.make``; ``gains`` passed on), a policy
    object with ``act_batch(obs (E, N, D)) -> (E, N)`` and ``reset()`` (analytic controllers,
    :func:`training.load_policy`), or a callable ``(scenario, n_envs) -> policy``.
    ``progress`` is an optional callable ``progress(n_steps_done)``.

    ``decision_interval`` k: the policy is asked every k control steps and its action held in
    between (as a view built with ``decision_interval=k`` does); default: the policy's own
    (``policy.decision_interval``, 1 for analytic controllers). A controller named by string
    is built for that rate; a policy object must already decide at it. Everything is still
    recorded at every control step, so the metrics are on the same grid for every rate.
    """
    sc = make_scenario(scenario)
    if decision_interval is not None:
        decision_interval = check_decision_interval(decision_interval)
    seed_list = (
        list(range(seeds)) if isinstance(seeds, (int, np.integer)) else [int(s) for s in seeds]
    )
    if not seed_list:
        raise ValueError("seeds must name at least one seed")
    n_env, m, T = len(seed_list), sc.order, sc.max_steps
    core = BatchedCore(sc, n_env)
    pol, k_hold, obs = start_episodes(policy, core, seed_list, decision_interval, **gains)
    name = getattr(pol, "name", type(pol).__name__)
    t = np.arange(T + 1) * sc.control_dt
    lay = core.layout
    xs = lay["x_measured"]
    # per-step records, time-major (contiguous appends), stacked once at the end
    rec: dict[str, list[np.ndarray]] = {
        k: [] for k in ("state", "x_meas", "gamma", "u_cmd", "u_app", "reward", "sig")
    }
    est_rec: dict[str, list[np.ndarray]] = {}
    rec["state"].append(core.x.copy())
    rec["x_meas"].append(obs[..., xs].astype(float))
    rec["gamma"].append(core.measured()[1])
    sig_cols = [SIGNALS[name] for name in FAULT_SIGNALS]
    div = DivergenceMask(n_env)
    for k, res in drive(pol, core, obs, k_hold, T):
        obs = res.obs
        rec["u_cmd"].append(res.u_commanded)
        rec["u_app"].append(res.u_applied)
        rec["reward"].append(res.reward)
        rec["sig"].append(res.signals[..., sig_cols])
        rec["gamma"].append(res.gamma)
        if record_estimates:
            for key, val in getattr(pol, "estimates", {}).items():
                est_rec.setdefault(key, []).append(val)
        keep_state, alive = div.update(res, k)
        rec["state"].append(np.where(keep_state[:, None, None], res.state, np.nan))
        rec["x_meas"].append(np.where(alive[:, None, None], obs[..., xs].astype(float), np.nan))
        if progress is not None:
            progress(k + 1)
    alive, div_step = div.alive, div.step

    def stacked(items: list[np.ndarray], length: int, fill: float) -> np.ndarray:
        """Time axis last, padded with ``fill`` when every seed diverged early."""
        out = np.full(items[0].shape + (length,), fill)
        out[..., : len(items)] = np.stack(items, axis=-1)
        return out

    state = stacked(rec["state"], T + 1, np.nan)
    x_meas = stacked(rec["x_meas"], T + 1, np.nan)
    gamma = stacked(rec["gamma"], T + 1, 0.0)
    u_cmd, u_app, reward = (stacked(rec[k], T, 0.0) for k in ("u_cmd", "u_app", "reward"))
    sig_all = stacked(rec["sig"], T, 0.0)  # (S, N, n_signals, T)
    sig = {name: sig_all[:, :, j] for j, name in enumerate(FAULT_SIGNALS)}
    estimates = {key: stacked(vals, T, np.nan) for key, vals in est_rec.items()}
    y_r = sc.reference.derivatives(t, m)[:, 0]
    error = state[:, :, 0] - y_r
    sig["sensor_gain"] = gamma
    return Rollout(
        scenario=sc.to_dict(), policy=name, seeds=np.array(seed_list), t=t, y_r=y_r, state=state,
        error=error, x_measured=x_meas, u_commanded=u_cmd, u_applied=u_app, signals=sig,
        estimates=estimates, diverged=~alive, diverged_step=div_step, reward=reward,
    )  # fmt: skip


def start_episodes(
    policy: Any, core: BatchedCore, seeds: list[int], decision_interval: int | None = None,
    **gains: Any,
) -> tuple[Any, int, np.ndarray]:  # fmt: skip
    """Build ``policy`` for ``core`` and reset both: ``(policy, k_hold, obs)`` with ``k_hold``
    the control steps per decision (a policy object must decide at ``decision_interval`` when
    one is given)."""
    pol = _build_policy(policy, core, decision_interval, **gains)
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


def _build_policy(policy: Any, core: BatchedCore, decision_interval: int | None, **gains: Any):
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
