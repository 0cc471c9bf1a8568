"""Running episodes, one way for every evaluation: :func:`start_episodes` builds a policy for
a batched core and resets both, :func:`drive` steps them, :class:`Recorder` keeps what the
evaluation needs (a rollout everything, a sweep chunk what its metrics read) and
:class:`DivergenceMask` what stays finite after a divergence."""

from __future__ import annotations

import os
import threading
from typing import Any

import numpy as np

from mas_envs.batched import FAULT_SIGNAL_COLUMNS, FAULT_SIGNALS, BatchedCore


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
        if np.count_nonzero(res.diverged) == n_env:  # .all() costs 3.5 times as much
            return


class DivergenceMask:
    """Which envs' records stay finite: an env that diverges in step ``k`` keeps that step's
    (out-of-bounds) state, later samples are NaN; ``step`` ``(E,)`` the step count at
    divergence (-1: never)."""

    def __init__(self, n_env: int):
        self.alive = np.ones(n_env, bool)
        self.step = np.full(n_env, -1)
        #: no env has diverged yet (both masks all True: a record can skip them)
        self.all_alive = True

    def update(self, res, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(keep_state, alive)`` masks after step ``k`` (``res`` its StepResult)."""
        if not np.count_nonzero(res.diverged):  # 0.4 µs, against 1.3 µs for .any()
            return self.alive, self.alive
        self.all_alive = False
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


#: control steps a small batch's :class:`Recorder` keeps (their StepResults) before writing
#: them into its arrays at once
BLOCK = 128

#: batches of at most this many envs keep each step's results and write :data:`BLOCK` of them
#: at once (one append per step instead of ten array writes: about 10 µs per step at E = 1);
#: larger batches write each step at once, while its arrays are still in cache (keeping them
#: cost 4-11 % of a rollout at E = 1024, measured side by side)
KEEP_MAX_ENVS = 64


def _stack(arrays: list[np.ndarray]) -> np.ndarray:
    """``np.stack(arrays)``; one array as a view (one copy into the record, not two). Arrays of
    one shape (every step's) are concatenated and reshaped, the same values: for 128 steps of
    an ``(1, 4)`` array 22 against 64 µs, about 3 µs per control step of a full record at E = 1."""
    if len(arrays) == 1:
        return arrays[0][None]
    shape = getattr(arrays[0], "shape", ())
    if shape and all(type(a) is np.ndarray and a.shape == shape for a in arrays):
        return np.concatenate(arrays).reshape((len(arrays), *shape))
    return np.stack(arrays)


#: record arrays of at least this many bytes are filled by two threads when allocated
PREFAULT_MIN_BYTES = 32 << 20


def _prefault(arr: np.ndarray, fill: float) -> None:
    """Fill ``arr`` with ``fill`` in two halves on two threads (numpy's fill releases the GIL).

    A rollout's record is fresh memory, and the operating system's work when a page is first
    touched (a fault, zeroing, on Linux often a huge-page compaction) made most of its cost:
    0.4-1.2 s for the 918 MB of 1024 seeds x 20 s, against 0.05 s to write the same arrays
    again. Two threads split that work. The values are those a later step writes or the fill
    the record would show anyway."""
    flat = arr.reshape(-1)  # a fresh C-contiguous array: a view
    half = flat.size // 2
    other = threading.Thread(target=flat[:half].fill, args=(fill,))
    other.start()
    flat[half:].fill(fill)
    other.join()


#: the prefix of an estimate's array in a Recorder (an estimate may share a recorded name)
_ESTIMATE = "estimate:"


class _TimeLast:
    """A :class:`Recorder` array, read time-last (``rec.state`` ``(E, N, m, T+1)``): a view of
    the time-first array the steps are written into."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, rec: Recorder | None, owner: type | None = None) -> Any:
        if rec is None:
            return self
        return rec._time_last(self.name)


class Recorder:
    """The trajectories of a batch of episodes as :func:`drive` runs them, time last.

    Always: ``output`` y_i ``(E, N, T+1)`` (NaN after a divergence) and ``u_commanded`` /
    ``u_applied`` ``(E, N, T)`` — what the metrics read. With ``full``: also ``state``
    ``(E, N, m, T+1)``, ``x_measured`` (same shape), ``sensor_gain`` Γ ``(E, N, m, T+1)``,
    ``reward`` ``(E, N, T)``, the :data:`~mas_envs.batched.FAULT_SIGNALS` ``(E, N, 4, T)``
    and the policy's ``estimates`` (name -> ``(E, N, ..., T)``). Samples after every env
    diverged keep their fill (NaN for states and estimates, 0 for the rest).

    Each array is stored time-first (``(T+1, E, N, m)``: one step is one contiguous write)
    and read as its time-last view (``np.moveaxis``, not C-contiguous; no copy). Copying
    the steps into C-contiguous time-last arrays, 128 steps at a time, took 1.38 s of a
    2.99 s rollout of 1024 seeds × 5 s (the ``zero`` controller, profiled). Small batches
    (:data:`KEEP_MAX_ENVS`) keep each step as it came (its StepResult, which the core never
    writes again, and the estimates) and write :data:`BLOCK` of them at once.
    """

    output = _TimeLast()
    u_commanded = _TimeLast()
    u_applied = _TimeLast()
    state = _TimeLast()
    x_measured = _TimeLast()
    sensor_gain = _TimeLast()
    reward = _TimeLast()
    fault_signals = _TimeLast()

    def __init__(self, core: BatchedCore, obs: np.ndarray, n_steps: int, full: bool = True):
        E, N, m, T = core.n_envs, core.n_agents, core.m, n_steps
        self.full, self.n_steps = full, T
        self.divergence = DivergenceMask(E)
        #: name -> (time-first array, fill, offset: 1 where sample 0 is the initial state)
        self._out: dict[str, tuple[np.ndarray, float, int]] = {}
        self._written = 0  # steps written into the arrays (the rest show their fill)
        #: steps kept, not yet written: (StepResult, estimates, keep, alive)
        self._pending: list[tuple[Any, dict[str, np.ndarray], np.ndarray, np.ndarray]] = []
        self._keep_steps = E <= KEEP_MAX_ENVS
        self._alloc("output", (E, N), np.nan, 1)[0] = core.x[..., 0]
        self._alloc("u_commanded", (E, N), 0.0)
        self._alloc("u_applied", (E, N), 0.0)
        self._estimates: list[str] = []  # the policy's estimates, in the order they came
        if not full:
            return
        self._xs = core.layout["x_measured"]
        self._alloc("state", (E, N, m), np.nan, 1)[0] = core.x
        self._alloc("x_measured", (E, N, m), np.nan, 1)[0] = obs[..., self._xs].astype(float)
        self._alloc("sensor_gain", (E, N, m), 0.0, 1)[0] = core.measured()[1]
        self._alloc("reward", (E, N), 0.0)
        self._alloc("fault_signals", (E, N, len(FAULT_SIGNALS)), 0.0)

    def _alloc(self, name: str, shape: tuple[int, ...], fill: float, offset: int = 0):
        """A time-first array of ``offset + n_steps`` samples; filled where no step is written
        (:meth:`_time_last`), and from :data:`PREFAULT_MIN_BYTES` on also when allocated, by
        two threads (:func:`_prefault`)."""
        arr = np.empty((offset + self.n_steps,) + shape)
        if arr.nbytes >= PREFAULT_MIN_BYTES and (os.cpu_count() or 1) > 1:
            _prefault(arr, fill)
        self._out[name] = (arr, fill, offset)
        return arr

    def _time_last(self, name: str) -> np.ndarray:
        """The array ``name`` as recorded so far, time last (a view)."""
        self._write()
        arr, fill, offset = self._out[name]
        arr[offset + self._written :] = fill  # the steps not recorded (yet)
        return np.moveaxis(arr, 0, -1)

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        """The policy's estimates, name -> ``(E, N, ..., T)``."""
        return {key: self._time_last(_ESTIMATE + key) for key in self._estimates}

    def add(self, k: int, res: Any, estimates: dict[str, np.ndarray] | None = None) -> None:
        """Record control step ``k`` (``res`` its StepResult; ``estimates`` the policy's, fresh
        arrays); steps come in order 0, 1, …"""
        if k != self._written + len(self._pending):
            raise ValueError(f"steps come in order: got step {k}, expected "
                             f"{self._written + len(self._pending)}")  # fmt: skip
        estimates = estimates if self.full and estimates else {}
        for key in estimates:
            if key not in self._estimates:  # an estimate first seen at step k: NaN before it
                self._estimates.append(key)
                self._alloc(_ESTIMATE + key, np.shape(estimates[key]), np.nan)[:k] = np.nan
        keep, alive = self.divergence.update(res, k)  # fresh masks whenever they change
        self._pending.append((res, estimates, keep, alive))
        if not self._keep_steps or len(self._pending) == BLOCK:
            self._write()

    def _write(self) -> None:
        """Write the kept steps into the arrays, time-first."""
        steps, self._pending = self._pending, []
        if not steps:
            return
        results = [step[0] for step in steps]
        if self.divergence.all_alive:  # no env has diverged: the masks select everything
            masked = masked_x = False
        else:
            keep = _stack([step[2] for step in steps])  # (n, E)
            alive = _stack([step[3] for step in steps])
            masked, masked_x = not keep.all(), not alive.all()
        y = _stack([r.state[..., 0] for r in results])
        rows = {
            "u_commanded": _stack([r.u_commanded for r in results]),
            "u_applied": _stack([r.u_applied for r in results]),
            "output": np.where(keep[..., None], y, np.nan) if masked else y,
        }
        if self.full:
            x = _stack([r.state for r in results])
            obs_x = _stack([r.obs[..., self._xs] for r in results])  # float32, widened on store
            rows["state"] = np.where(keep[..., None, None], x, np.nan) if masked else x
            rows["x_measured"] = (
                np.where(alive[..., None, None], obs_x, np.nan) if masked_x else obs_x
            )
            rows["sensor_gain"] = _stack([r.gamma for r in results])
            rows["reward"] = _stack([r.reward for r in results])
            rows["fault_signals"] = _stack([r.signals[..., FAULT_SIGNAL_COLUMNS] for r in results])
            for key in self._estimates:
                values = [step[1].get(key) for step in steps]
                if any(v is None for v in values):  # a step without it: NaN
                    fill = np.full(self._out[_ESTIMATE + key][0].shape[1:], np.nan)
                    values = [fill if v is None else v for v in values]
                rows[_ESTIMATE + key] = _stack(values)
        k0, n = self._written, len(steps)
        for name, values in rows.items():
            arr, _, offset = self._out[name]
            arr[offset + k0 : offset + k0 + n] = values
        self._written += n
