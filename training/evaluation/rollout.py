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
from mas_envs.batched import FAULT_SIGNALS
from mas_envs.config.validation import check_decision_interval
from mas_envs.files import atomic_write
from training.evaluation.episodes import Recorder, drive, start_episodes


@dataclass
class Rollout:
    """Recorded trajectories of ``S`` seeds, ``N`` followers, ``T`` control steps.

    Sample grids: ``t`` ``(T+1,)`` = 0, Δ, …, T·Δ for states, errors and measurements;
    inputs and fault/attack signals are held over ``[t_k, t_{k+1})`` and have ``T`` samples
    on ``t[:-1]``. After a seed diverges its errors and states are NaN (metrics: inf).

    A fresh rollout's arrays are time-last views of time-first memory (the record writes one
    step contiguously; ``np.ascontiguousarray`` gives a C-contiguous copy); a loaded one's
    are C-contiguous. The values, and every metric, are the same either way.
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
        """docs/model.md §7 metrics per seed (and per follower), :func:`training.evaluation.metrics.compute_all`."""
        from training.evaluation.metrics import compute_all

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
    rec = Recorder(core, obs, T)
    for k, res in drive(pol, core, obs, k_hold, T):
        rec.add(k, res, getattr(pol, "estimates", {}) if record_estimates else None)
        if progress is not None:
            progress(k + 1)
    y_r = sc.reference.derivatives(t, m)[:, 0]
    sig = {name: rec.fault_signals[:, :, j] for j, name in enumerate(FAULT_SIGNALS)}
    sig["sensor_gain"] = rec.sensor_gain
    return Rollout(
        scenario=sc.to_dict(), policy=name, seeds=np.array(seed_list), t=t, y_r=y_r,
        state=rec.state, error=rec.state[:, :, 0] - y_r, x_measured=rec.x_measured,
        u_commanded=rec.u_commanded, u_applied=rec.u_applied, signals=sig,
        estimates=rec.estimates, diverged=~rec.divergence.alive,
        diverged_step=rec.divergence.step, reward=rec.reward,
    )  # fmt: skip
