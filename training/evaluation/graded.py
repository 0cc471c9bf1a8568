"""Graded scores of the benchmark (docs/benchmark.md, "Graded score"): a per-episode score in
[0, 1] from the §7 team metrics, beside the binary success of the scorecard.

An episode's **graded score** is the mean of two clipped log-linear ramps, one on the team
steady-state error (SSE) and one on the team settling time (ST)::

    g = (r(SSE; SSE_ref, SSE_floor) + r(ST; ST_ref, ST_floor)) / 2       (0 if diverged)
    r(x; ref, floor) = clip(log(floor / x) / log(floor / ref), 0, 1)

so ``r`` is 1 at or below the reference level, 0 at or beyond the floor (and for ``inf``: never
settled), and falls linearly in ``log x`` between: continuous and non-increasing in each metric.
The reference levels (:data:`REFERENCE`) are the same for every task; the floors are the task's
own zero-control level (:func:`task_floor`), so an episode no better than doing nothing, in
both metrics, scores 0, and the zero controller scores 0 on every task. Control effort is not
used.

A task's score is the mean over its episodes, a run's score the mean over the suite's tasks
with equal weight (the binary score's aggregate), a method of several runs the IQM of its runs'
scores; the CIs are the binary scorecard's stratified bootstraps. Between two methods the
scorecard gives the **probability of improvement**
(:func:`training.evaluation.stats.probability_of_improvement`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mas_envs.files import strict_number
from training.evaluation.adversarial_track import worst
from training.evaluation.metrics import COLUMNS
from training.evaluation.stats import method_score, probability_of_improvement

#: the level at or below which a metric earns full credit (docs/benchmark.md argues the values):
#: SSE 0.05 is half the settling band δ = 0.1, a third of the success rule's 0.15 and 10 % of the
#: leader's amplitude 0.5; ST 1 s is a fifth of the success rule's 5 s and 5 % of the horizon
REFERENCE: dict[str, float] = {"steady_state_error": 0.05, "settling_time": 1.0}
#: the controller whose episodes set each task's floor
FLOOR_CONTROLLER = "zero"
_COL = {c: j for j, c in enumerate(COLUMNS)}


def ramp(x: Any, ref: float, floor: float) -> np.ndarray:
    """``clip(log(floor / x) / log(floor / ref), 0, 1)``: 1 for ``x <= ref``, 0 for ``x >=
    floor`` (``inf`` and NaN included), log-linear between. Needs ``0 < ref < floor``."""
    if not 0 < ref < floor:
        raise ValueError(f"a ramp needs 0 < reference < floor; got reference {ref}, floor {floor}")
    x = np.asarray(x, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.log(floor / x) / np.log(floor / ref)
    return np.where(x <= ref, 1.0, np.where(x < floor, r, 0.0))


def episode_scores(
    rows: np.ndarray, floor: Mapping[str, float], reference: Mapping[str, float] = REFERENCE
) -> np.ndarray:
    """The graded score of every episode of ``rows`` (a benchmark task's ``(n, len(COLUMNS))``
    metrics) against a task's ``floor`` (:func:`task_floor`)."""
    rows = np.asarray(rows, float)
    g = 0.5 * sum(ramp(rows[:, _COL[k]], reference[k], floor[k]) for k in REFERENCE)
    return np.where(rows[:, _COL["diverged"]] == 0, g, 0.0)


def task_floor(
    zero_rows: np.ndarray, horizon: float, task: str = "the task",
    reference: Mapping[str, float] = REFERENCE,
) -> dict[str, float]:  # fmt: skip
    """A task's floor from the zero controller's episodes on it: its best (smallest) team SSE
    and its best team settling time, the latter capped at the episode's ``horizon`` (a
    settling time at the end of the episode is no settling). Refused with a ``ValueError``
    when the zero controller diverges in every episode or already reaches a reference level."""
    rows = np.asarray(zero_rows, float)
    ok = rows[:, _COL["diverged"]] == 0
    sse = rows[ok, _COL["steady_state_error"]]
    st = rows[ok, _COL["settling_time"]]
    if not np.isfinite(sse).any():
        raise ValueError(
            f"the {FLOOR_CONTROLLER} controller diverges in every episode of {task}: no floor"
        )
    floor = {"steady_state_error": float(np.min(sse[np.isfinite(sse)])),
             "settling_time": float(min(np.min(st, initial=np.inf), horizon))}  # fmt: skip
    for k, v in floor.items():
        if not v > reference[k]:
            raise ValueError(
                f"the {FLOOR_CONTROLLER} controller reaches {k} {v:g} on {task}, at or below the "
                f"reference {reference[k]:g}: the task has no room for a graded score"
            )
    return floor


def _scores(task, data: np.ndarray | str, floor: Mapping[str, float]) -> np.ndarray:
    if isinstance(data, str):  # the method cannot run on the task: every episode scores 0
        return np.zeros(task.n_episodes())
    if task.kind == "adversarial":  # the worst graded score over the attacker pool
        return worst(task, episode_scores(data, floor))
    return episode_scores(data, floor)


def graded_card(
    s, suite_hash: str, members: Mapping[str, Sequence[Any]], rows, floors: Mapping[str, dict]
) -> dict[str, Any]:
    """The graded scorecard: per method its score and CI, per task its score, and the
    probability of improvement over the next method in rank order. ``members`` and ``rows``
    as for :func:`training.evaluation.benchmark.scorecard`; ``floors`` by task name."""
    methods, episodes = {}, {}
    for name, runs in members.items():
        per_run = [[_scores(t, rows[r.name][t.name], floors[t.name]) for t in s.tasks]
                   for r in runs]  # fmt: skip
        run_scores, score, lo, hi = method_score(per_run)  # run_scores: (runs, tasks)
        tasks = {}
        for j, t in enumerate(s.tasks):
            tasks[t.name] = {"score": float(run_scores[:, j].mean()),
                             "n_episodes": int(sum(len(p[j]) for p in per_run))}  # fmt: skip
            errors = [rows[r.name][t.name] for r in runs if isinstance(rows[r.name][t.name], str)]
            if errors:
                tasks[t.name]["error"] = errors[0]
        methods[name] = {"score": score, "score_ci": [lo, hi], "runs": [r.source for r in runs],
                         "kind": runs[0].kind, "tasks": tasks}  # fmt: skip
        episodes[name] = [np.concatenate([p[j] for p in per_run]) for j in range(len(s.tasks))]
    order = sorted(methods, key=lambda n: -methods[n]["score"])
    for a, b in zip(order, order[1:]):
        p, lo, hi = probability_of_improvement(episodes[a], episodes[b])
        methods[a]["improvement_over_next"] = {"method": b, "probability": p, "ci": [lo, hi]}
    return {
        "suite": s.version,
        "suite_hash": suite_hash,
        "score": "graded episode score (docs/benchmark.md) averaged over each task's episodes, "
        "then over the suite's tasks with equal weight; several runs of a method: the IQM of "
        "their scores",
        "episode_score": "(r(SSE) + r(ST)) / 2, 0 if diverged; r(x) = clip(log(floor / x) / "
        "log(floor / reference), 0, 1)",
        "reference": dict(REFERENCE),
        "floor": f"per task: the {FLOOR_CONTROLLER} controller's smallest team SSE and "
        "settling time over the task's episodes (settling capped at the episode's duration)",
        "floors": {t: {k: strict_number(v) for k, v in f.items()} for t, f in floors.items()},
        "methods": {n: methods[n] for n in order},
    }


def markdown(card: dict[str, Any], s) -> str:
    """The graded scorecard as a table: score, CI, the probability of improvement over the
    next method, and every task's score."""
    names = [t.name for t in s.tasks]
    ref = card["reference"]
    lines = [
        f"# Graded scorecard: suite {card['suite']}",
        "",
        f"Suite hash `{card['suite_hash'][:16]}…`. Score: {card['score']}. Episode score: "
        f"{card['episode_score']}; reference SSE {ref['steady_state_error']:g}, settling time "
        f"{ref['settling_time']:g} s; floor: {card['floor']}. P(>next): the probability that "
        "an episode of the method scores higher than one of the next method, averaged over "
        "the tasks, with its 95 % CI.",
        "",
        "| method | score [95 % CI] | P(>next) [95 % CI] | " + " | ".join(names) + " |",
        "|" + "---|" * (len(names) + 3),
    ]
    exploit = any("exploit" in m for m in card["methods"].values())
    if exploit:  # a fresh attacker's score, beside the suite's (not in it)
        lines[-2] = lines[-2].replace(" | P(>next)", " | exploit | P(>next)")
        lines[-1] += "---|"
    for name, m in card["methods"].items():
        lo, hi = m["score_ci"]
        poi = m.get("improvement_over_next")
        p = f"{poi['probability']:.2f} [{poi['ci'][0]:.2f}, {poi['ci'][1]:.2f}]" if poi else "—"
        if exploit:
            x = m.get("exploit", {})
            p = (f"{x['score']:.3f}" if "score" in x else x.get("error", "—")) + f" | {p}"
        cells = [f"{m['tasks'][t]['score']:.3f}" for t in names]
        lines.append(f"| {name} | {m['score']:.3f} [{lo:.3f}, {hi:.3f}] | {p} | "
                     + " | ".join(cells) + " |")  # fmt: skip
    return "\n".join(lines) + "\n"


__all__ = ["REFERENCE", "episode_scores", "graded_card", "ramp", "task_floor"]
