"""Aggregate statistics of the tables and the benchmark: the interquartile mean and
stratified-bootstrap confidence intervals (Agarwal et al. 2021, the method of ``rliable``)."""

from __future__ import annotations

import numpy as np


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % of all entries (25 % trimmed each side,
    as ``scipy.stats.trim_mean(x, 0.25)``). ``inf`` entries are sorted last, so a method that
    diverges in fewer than a quarter of the episodes still gets a finite IQM."""
    x = np.sort(np.asarray(scores, float).reshape(-1))
    n = len(x)
    cut = int(0.25 * n)
    middle = x[cut : n - cut]
    with np.errstate(invalid="ignore"):
        return float(np.mean(middle))


def stratified_bootstrap_ci(
    scores: np.ndarray, reps: int = 2000, level: float = 0.95, seed: int = 0, statistic=None
) -> tuple[float, float]:
    """Percentile CI of ``statistic`` (default :func:`iqm` of all entries) for a ``(runs,
    tasks)`` matrix: each replicate resamples the runs with replacement independently in every
    task (column). With one run the tasks are resampled instead (plain bootstrap over
    evaluation seeds)."""
    statistic = iqm if statistic is None else statistic
    s = np.asarray(scores, float)
    if s.ndim != 2:
        raise ValueError(f"scores must be (runs, tasks), got shape {s.shape}")
    rng = np.random.default_rng(seed)
    n_runs, n_tasks = s.shape
    stats = np.empty(reps)
    for r in range(reps):
        if n_runs > 1:
            idx = rng.integers(0, n_runs, size=(n_runs, n_tasks))
            sample = np.take_along_axis(s, idx, axis=0)
        else:
            sample = s[:, rng.integers(0, n_tasks, size=n_tasks)]
        stats[r] = statistic(sample)
    with np.errstate(invalid="ignore"):
        lo, hi = np.percentile(stats, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


def task_bootstrap_ci(
    per_task: list[np.ndarray], reps: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile CI of the mean over tasks of each task's mean (``per_task``: one array of
    episode scores per task): each replicate resamples the episodes of every task with
    replacement, independently (stratified by task)."""
    rng = np.random.default_rng(seed)
    stats = np.empty(reps)
    arrays = [np.asarray(a, float) for a in per_task]
    for r in range(reps):
        stats[r] = np.mean([a[rng.integers(0, len(a), len(a))].mean() for a in arrays])
    lo, hi = np.percentile(stats, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)
