"""A sweep's work in chunks: :class:`Thresholds` (what an episode's success is),
:func:`plan` (the cells grouped by what their cores share, cut into chunks) and
:func:`run_chunk` (one chunk's per-episode metrics, computed the same way wherever it runs:
this process, a Ray worker, a benchmark task)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from mas_envs.batched import BatchedCore
from mas_envs.config.validation import check_range
from mas_envs.files import safe_name
from mas_envs.sharing import shared_part
from training.evaluation.episodes import Recorder, drive, start_episodes
from training.evaluation.grid import Grid, SweepError
from training.evaluation.methods import Method, policy_of
from training.evaluation.metrics import COLUMNS, METRICS, compute_all


@dataclass(frozen=True)
class Thresholds:
    """Success of an episode: no divergence, settling time ≤ ``st_max`` (band ``delta``) and
    steady-state error (from ``t_ss``) ≤ ``sse_max``. A cell is in the success region when at
    least ``success_fraction`` of its seeds succeed."""

    st_max: float = 5.0
    sse_max: float = 0.15
    success_fraction: float = 0.9
    delta: float = 0.1
    t_ss: float = 10.0

    def __post_init__(self) -> None:
        for name, v in asdict(self).items():
            fraction = name == "success_fraction"
            check_range(name, v, 0.0, 1.0 if fraction else math.inf, low_open=True,
                        allow_inf=not fraction, error=SweepError)  # fmt: skip


@dataclass(frozen=True)
class Chunk:
    """Episodes ``(cells[j], seeds[j])`` of one method on one core."""

    method: int
    group: int
    start: int
    cells: tuple[int, ...]
    seeds: tuple[int, ...]

    def file_name(self, methods: Sequence[Method]) -> str:
        name = safe_name(methods[self.method].name)
        return f"{self.method:02d}-{name}__g{self.group:03d}__{self.start:07d}.npy"


# ------------------------------------------------------------------------------ planning
def plan(grid: Grid, n_methods: int, seeds: Sequence[int], chunk_size: int) -> list[Chunk]:
    """The chunks of a sweep: per method, the cells grouped by what their cores must share
    (all of them, unless an axis changes the plant, timing or graph), cut at ``chunk_size``."""
    groups: dict[str, list[int]] = {}
    for cell in range(grid.n_cells):
        key = json.dumps(shared_part(grid.scenario(cell)), sort_keys=True, default=str)
        groups.setdefault(key, []).append(cell)
    chunks = []
    for m in range(n_methods):
        for g, cells in enumerate(groups.values()):
            items = [(c, s) for c in cells for s in seeds]
            for start in range(0, len(items), chunk_size):
                part = items[start : start + chunk_size]
                chunks.append(Chunk(m, g, start, tuple(c for c, _ in part),
                                    tuple(s for _, s in part)))  # fmt: skip
    return chunks


# ------------------------------------------------------------------------------ one chunk
#: episodes whose metrics are computed at once: their time-last copies (the record is stored
#: time-first) are 4 MB each instead of 65 MB for a chunk of 1024 (wall time against a chunk
#: computed all at once, side by side: 0.97x-1.07x, not resolved by these VMs)
METRIC_SLAB = 64


def run_chunk(grid: Grid, chunk: Chunk, method: Method, thr: Thresholds) -> np.ndarray:
    """``(n_episodes, len(COLUMNS))`` float64 metrics of ``chunk``: the numbers
    :func:`training.evaluation.rollout.rollout` + ``Rollout.metrics`` give for each episode's
    scenario and seed alone."""
    scs = [grid.scenario(c) for c in chunk.cells]
    sc = scs[0]
    core = BatchedCore.from_scenarios(scs)
    pol, k_hold, obs = start_episodes(policy_of(method), core, list(chunk.seeds))
    T = sc.max_steps
    rec = Recorder(core, obs, T, full=False)  # what the metrics read: outputs and inputs
    for k, res in drive(pol, core, obs, k_hold, T):
        rec.add(k, res)
    t = np.arange(T + 1) * sc.control_dt
    y_r = sc.reference.derivatives(t, sc.order)[:, 0]
    y_all, u_c, u_a, alive = rec.output, rec.u_commanded, rec.u_applied, rec.divergence.alive
    out = np.empty((core.n_envs, len(COLUMNS)))
    for e0 in range(0, core.n_envs, METRIC_SLAB):  # each episode's metrics are its own
        sl = slice(e0, e0 + METRIC_SLAB)
        y = y_all[sl]  # time-last views: the compiled metrics read any layout
        m = compute_all(t, y - y_r, y, u_c[sl], u_a[sl], diverged=~alive[sl], delta=thr.delta,
                        t_ss=thr.t_ss, t_u=t[:-1], dt=sc.control_dt)  # fmt: skip
        for j, key in enumerate(METRICS.values()):
            out[sl, j] = m[key]
    out[:, -1] = success(out, thr)
    return out


def success(rows: np.ndarray, thr: Thresholds) -> np.ndarray:
    """1.0 where an episode (a row of :data:`COLUMNS`) succeeded, else 0.0."""
    col = {c: j for j, c in enumerate(COLUMNS)}
    with np.errstate(invalid="ignore"):
        ok = (
            (rows[:, col["diverged"]] == 0)
            & (rows[:, col["settling_time"]] <= thr.st_max)
            & (rows[:, col["steady_state_error"]] <= thr.sse_max)
        )
    return ok.astype(float)
