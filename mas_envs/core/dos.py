"""Denial of service on communication links (docs/model.md §4): the attack's configuration,
its interval schedule (given or drawn per episode) and the lookup "is this link blocked at
t", which :mod:`mas_envs.core.network` applies to the received values."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mas_envs.config.validation import ScenarioError, check_range
from mas_envs.core.windowed import in_window


@dataclass(frozen=True)
class DoSAttack:
    """Denial of service on communication links.

    ``intervals`` gives explicit ``(start, end)`` attack intervals; otherwise they are drawn per
    episode (seeded) on ``[onset, end)``: alternating quiet and attack periods with exponential
    lengths, attack mean ``mean_duration`` and quiet mean ``mean_duration·(1 - d)/d`` so that the
    long-run fraction of attacked time is the ``duty_cycle`` d. ``links`` lists ``(i, j)`` pairs
    (i receives from j, j = 0 the leader); empty means every link. ``per_link`` draws an
    independent schedule per link instead of one shared by all.
    """

    duty_cycle: float = 0.3
    mean_duration: float = 0.5
    intervals: tuple[tuple[float, float], ...] = ()
    links: tuple[tuple[int, int], ...] = ()
    per_link: bool = False
    onset: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        check_range("dos duty_cycle", self.duty_cycle, 0.0, 1.0, low_open=True, high_open=True)
        check_range("dos mean_duration", self.mean_duration, 0.0, low_open=True)
        check_range("dos onset", self.onset, 0.0)
        check_range("dos end", self.end, 0.0, allow_inf=True)
        for a, b in self.intervals:
            if not (0 <= a < b):
                raise ScenarioError(
                    f"dos interval ({a}, {b}) is not allowed; need 0 <= start < end"
                )
        for i, j in self.links:
            if i < 1 or j < 0 or i == j:
                raise ScenarioError(
                    f"dos link ({i}, {j}) is not allowed; need receiver i >= 1, sender j >= 0 "
                    "(0 = leader), i != j"
                )

    def draw_intervals(
        self, n_env: int, n_groups: int, horizon: float, rng: np.random.Generator
    ) -> np.ndarray:
        """Attack intervals ``(E, G, K, 2)`` (padded with ``inf``)."""
        if self.intervals:
            iv = np.asarray(self.intervals, float)
            return np.broadcast_to(iv, (n_env, n_groups) + iv.shape).copy()
        stop = min(self.end, horizon)
        quiet_mean = self.mean_duration * (1 - self.duty_cycle) / self.duty_cycle
        lists = []
        for _ in range(n_env * n_groups):
            t, ivs = self.onset, []
            while True:
                t += rng.exponential(quiet_mean)
                if t >= stop:
                    break
                d = rng.exponential(self.mean_duration)
                ivs.append((t, min(t + d, stop)))
                t += d
            lists.append(ivs)
        k = max(1, max(len(v) for v in lists))
        out = np.full((n_env * n_groups, k, 2), np.inf)
        for r, ivs in enumerate(lists):
            if ivs:
                out[r, : len(ivs)] = ivs
        return out.reshape(n_env, n_groups, k, 2)


def dos_blocked(intervals: np.ndarray, t: np.ndarray, ordered: bool = False) -> np.ndarray:
    """``(E, G)`` True where a DoS interval covers ``t`` ``(E,)``.

    ``ordered``: every row's intervals are sorted by start and disjoint (drawn schedules are;
    :func:`intervals_ordered` checks), so only the last interval starting at or before ``t`` can
    cover it — found by a binary search over the rows at once, ``O(log K)`` instead of ``O(K)``
    per step (a high duty cycle of short attacks draws thousands of intervals per episode).
    """
    starts, ends = intervals[..., 0], intervals[..., 1]
    k = starts.shape[-1]
    if not ordered or k <= 16:
        return np.any(in_window(starts, ends, t[:, None, None]), axis=-1)
    tt = t[:, None]
    lo = np.zeros(starts.shape[:2], np.intp)  # number of starts <= t, by bisection
    hi = np.full(starts.shape[:2], k, np.intp)
    while True:
        todo = lo < hi
        if not todo.any():
            break
        mid = (lo + hi) // 2
        go = np.take_along_axis(starts, np.minimum(mid, k - 1)[..., None], -1)[..., 0] <= tt
        lo = np.where(todo & go, mid + 1, lo)
        hi = np.where(todo & ~go, mid, hi)
    last = np.maximum(lo - 1, 0)[..., None]
    s = np.take_along_axis(starts, last, -1)[..., 0]
    e = np.take_along_axis(ends, last, -1)[..., 0]
    return (lo > 0) & in_window(s, e, tt)


def intervals_ordered(intervals: np.ndarray) -> bool:
    """Every row of ``(…, K, 2)`` intervals is sorted by start and disjoint (``inf`` padding
    last)."""
    starts, ends = intervals[..., 0], intervals[..., 1]
    with np.errstate(invalid="ignore"):  # inf - inf in the padding
        return bool(np.all(ends[..., :-1] <= starts[..., 1:]) and np.all(starts <= ends))
