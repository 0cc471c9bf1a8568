"""Aggregate statistics of the tables and the benchmark: the interquartile mean,
stratified-bootstrap confidence intervals and the probability of improvement (Agarwal et al.
2021, the methods of ``rliable``)."""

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


def runs_iqm_ci(run_scores: np.ndarray) -> tuple[float, float]:
    """CI of the IQM over runs of each run's mean over tasks, for a ``(runs, tasks)`` matrix of
    task scores: the runs resampled independently in every task (:func:`stratified_bootstrap_ci`)."""
    return stratified_bootstrap_ci(run_scores, statistic=lambda s: iqm(s.mean(axis=1)))


def method_score(per_run: list[list[np.ndarray]]) -> tuple[np.ndarray, float, float, float]:
    """A method's suite score from its episode scores, ``per_run[r][t]`` (run r, task t):
    ``(run_scores (runs, tasks), score, lo, hi)``. One run: the mean over tasks with the
    episode-level CI of :func:`task_bootstrap_ci`; several: the IQM over runs of each run's
    mean with :func:`runs_iqm_ci`."""
    run_scores = np.array([[a.mean() for a in tasks] for tasks in per_run])
    if len(per_run) == 1:
        lo, hi = task_bootstrap_ci(per_run[0])
        return run_scores, float(run_scores.mean()), lo, hi
    lo, hi = runs_iqm_ci(run_scores)
    return run_scores, iqm(run_scores.mean(axis=1)), lo, hi


def probability_of_improvement(
    x_tasks: list[np.ndarray], y_tasks: list[np.ndarray], reps: int = 2000,
    level: float = 0.95, seed: int = 0,
) -> tuple[float, float, float]:  # fmt: skip
    """rliable's probability of improvement ``P(X > Y)`` and its percentile CI: per task the
    probability that a score of X exceeds a score of Y (every pair of X's and Y's scores on
    the task, a tie counting 1/2: the Mann-Whitney U over the two sample sizes), averaged over
    the tasks with equal weight. ``x_tasks``, ``y_tasks``: one array of scores per task (a
    benchmark's episode scores). Each replicate resamples X's and Y's scores of every task with
    replacement, independently (stratified bootstrap). Returns ``(p, lo, hi)``."""
    if len(x_tasks) != len(y_tasks) or not x_tasks:
        raise ValueError(f"give X and Y the same tasks; got {len(x_tasks)} and {len(y_tasks)}")
    rng = np.random.default_rng(seed)
    point = np.empty(len(x_tasks))
    stats = np.empty((reps, len(x_tasks)))
    for m, (x, y) in enumerate(zip(x_tasks, y_tasks)):
        x, y = np.asarray(x, float), np.asarray(y, float)
        wins = (x[:, None] > y[None, :]) + 0.5 * (x[:, None] == y[None, :])  # (n_x, n_y)
        point[m] = wins.mean()
        # a replicate's P is sum_ij cx_i cy_j wins_ij / (n_x n_y), c the resample's counts
        cx = rng.multinomial(len(x), np.full(len(x), 1 / len(x)), size=reps)
        cy = rng.multinomial(len(y), np.full(len(y), 1 / len(y)), size=reps)
        stats[:, m] = np.sum((cx @ wins) * cy, axis=1) / (len(x) * len(y))
    lo, hi = np.percentile(stats.mean(axis=1), [50 * (1 - level), 50 * (1 + level)])
    return float(point.mean()), float(lo), float(hi)
