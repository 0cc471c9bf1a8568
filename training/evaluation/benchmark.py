"""``mas-envs benchmark``: every method on a frozen suite (:mod:`training.evaluation.suite`),
one scorecard with a headline score and its confidence interval (docs/benchmark.md).

Each (run, task) is computed with the sweep's own episode code
(:func:`training.evaluation.chunks.run_chunk`: the §7 metrics and the §12 success of every
episode, the numbers ``mas-envs compare`` gives for that scenario and seed) and written
atomically to ``OUT/episodes/<run>/<task>.npy`` as soon as it exists; a re-run skips what is on
disk, so an interrupted benchmark continues where it stopped.

**Score** of a run: the success rate averaged over the suite's tasks with equal weight, in
[0, 1]; its CI resamples each task's episodes (stratified bootstrap). A method given as several
runs (``NAME=RUN1,RUN2,...``: training seeds) scores the IQM of its runs' scores, and its CI
resamples the runs independently in every task (rliable's stratified bootstrap).

**Graded** (``graded=True``, ``--graded``): ``graded.{json,md}`` beside the scorecard, the same
episodes scored in [0, 1] by :mod:`training.evaluation.graded` against each task's floor, the
zero controller's episodes (a benchmarked ``zero``'s, else computed into ``OUT/floor/``). The
scorecard's files and numbers are the same with or without it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.batched import BatchedCore
from mas_envs.files import (
    atomic_write,
    check_out_dir,
    safe_name,
    strict_number,
    write_json,
    write_manifest,
)
from training.evaluation.adversarial_track import AttackTools, pool_rows, worst, worst_index
from training.evaluation.budget import check_episodes
from training.evaluation.chunks import Thresholds, plan, run_chunk
from training.evaluation.graded import FLOOR_CONTROLLER, REFERENCE, graded_card, ramp, task_floor
from training.evaluation.graded import markdown as graded_markdown
from training.evaluation.grid import SweepError
from training.evaluation.methods import ALL_CONTROLLERS, Method, resolve
from training.evaluation.metrics import COLUMNS
from training.evaluation.stats import iqm, method_score
from training.evaluation.suite import Suite, get_suite
from training.evaluation.sweep import cannot_run

DEFAULT_CONTROLLERS = ALL_CONTROLLERS
_COL = {c: j for j, c in enumerate(COLUMNS)}


def benchmark(
    controllers: Sequence[str] = DEFAULT_CONTROLLERS,
    policies: Sequence[Any] = (),
    suite: str = "v1",
    out_dir: str | Path = "results/benchmark",
    progress: bool = True,
    figures: bool = True,
    log: Callable[[str], None] = print,
    graded: bool = False,
    exploit: bool = False,
    attack_tools: AttackTools | None = None,
) -> dict[str, Any]:
    """Score every controller and policy on ``suite``; write ``scorecard.{json,md}`` (and a
    figure) in ``out_dir``; returns the scorecard.

    ``policies``: policy objects or :class:`~training.evaluation.methods.Method`, each a method of its
    own, or ``(NAME, [policies...])``: the runs (training seeds) of one method NAME.
    ``graded``: also write ``graded.{json,md}``, the graded scorecard
    (:mod:`training.evaluation.graded`), from the same episodes and the zero controller's.
    ``exploit`` (with ``graded``, a suite with an ``adversarial-full`` task): also train a fresh
    attacker against every method but the zero controller (``OUT/exploit/<method>/``,
    :func:`~training.evaluation.adversarial_track.exploit`) and report its graded score beside
    the method's, as ``exploit`` in ``graded.json``. ``attack_tools``
    (:class:`~training.evaluation.adversarial_track.AttackTools`; the project's:
    ``training.attack.attack_tools()``) loads the pool's attackers and trains the exploit's; a
    suite with adversarial tasks needs it."""
    out = check_out_dir(out_dir, "benchmark", replace=False)
    s = get_suite(suite)
    if exploit and not (graded and any(t.name == "adversarial-full" for t in s.tasks)):
        raise ValueError(f"--exploit needs --graded and a suite with an adversarial-full task "
                         f"(v2); suite {s.version} has none" if graded else
                         "--exploit needs --graded (its score is a graded one)")  # fmt: skip
    items = [(p[0], list(p[1])) if isinstance(p, tuple) else (None, [p]) for p in policies]
    sources = [src for _, runs in items for src in runs]
    if attack_tools is None and any(t.kind == "adversarial" for t in s.tasks):
        raise ValueError(f"suite {s.version} has adversarial tasks: pass attack_tools "
                         "(training.attack.attack_tools())")  # fmt: skip
    methods = _runnable(list(controllers), sources, s)  # names, loading, did-you-mean
    check_episodes(sum(t.n_episodes() for t in s.tasks) * len(methods), f"suite {suite}")
    thr = Thresholds(**s.thresholds)
    members: dict[str, list[Method]] = {m.name: [m] for m in methods[: len(controllers)]}
    learned = iter(methods[len(controllers) :])  # in the order of `sources`
    for name, runs in items:
        ms = [next(learned) for _ in runs]
        members[name or ms[0].name] = ms
    suite_hash = s.hash()

    out.mkdir(parents=True, exist_ok=True)
    write_manifest(out, "benchmark")
    rows: dict[str, dict[str, np.ndarray | str]] = {}
    bar = _bar(sum(t.n_episodes() for t in s.tasks) * len(methods), progress)
    for m in methods:
        rows[m.name] = {}
        folder = out / "episodes" / safe_name(m.name)
        folder.mkdir(parents=True, exist_ok=True)
        _claim(folder, {"suite": s.version, "suite_hash": suite_hash, "method": m.to_dict()},
               out, m.name)  # fmt: skip
        for task in s.tasks:
            rows[m.name][task.name] = _task_rows(task, m, thr, folder, bar, attack_tools)
    if bar is not None:
        bar.close()
    card = scorecard(s, suite_hash, members, rows)
    write_json(out / "scorecard.json", card)
    atomic_write(out / "scorecard.md", lambda p: p.write_text(markdown(card, s)))
    if figures:
        from training.evaluation.plots import plot_scorecard

        plot_scorecard(card, out / "scorecard.png")
    log(f"wrote {out / 'scorecard.json'}, scorecard.md{' and scorecard.png' if figures else ''}")
    if graded:
        floors = _floors(s, suite_hash, methods, rows, thr, out, attack_tools)
        gcard = graded_card(s, suite_hash, members, rows, floors)
        if exploit:
            _exploit(gcard, members, floors, out, log, attack_tools)
        write_json(out / "graded.json", gcard)
        atomic_write(out / "graded.md", lambda p: p.write_text(graded_markdown(gcard, s)))
        log(f"wrote {out / 'graded.json'} and graded.md")
    return card


def _runnable(controllers: list[str], sources: list[Any], s: Suite) -> list[Method]:
    """The methods (names, loading, did-you-mean), each checked now to run on some task of
    ``s``: a method that cannot run on a task scores 0 there (a global-mode policy on a
    graph-mode task, or the reverse), one that runs on none is refused."""
    try:
        methods = resolve(controllers, sources, "benchmark")
    except ValueError as exc:  # the did-you-mean message
        raise SweepError(str(exc)) from None
    for m in methods:
        error = cannot_run_suite(m, s)
        if error:
            raise SweepError(error)
    return methods


def cannot_run_suite(method: Method, s: Suite | str) -> str | None:
    """Why ``method`` can run on no task of suite ``s`` (one line), or None if it runs on one
    (each distinct observation layout and follower count tried on one env)."""
    s = get_suite(s)
    scenarios = {repr(t.scenario().observation_layout) + str(t.scenario().n_agents):
                 t.scenario() for t in s.tasks}  # fmt: skip
    errors = [cannot_run(method, BatchedCore(sc, 1)) for sc in scenarios.values()]
    if all(errors):
        return f"{errors[0]} (nor on any other task of suite {s.version})"
    return None


def _exploit(gcard: dict, members: dict[str, list[Method]], floors: dict, out: Path,
             log: Callable[[str], None], tools: AttackTools) -> None:  # fmt: skip
    """A fresh attacker against each method's first run (``exploit=True``)."""
    for name, runs in members.items():
        if runs[0].kind == "controller" and runs[0].source == FLOOR_CONTROLLER:
            continue
        folder = out / "exploit" / safe_name(name)
        try:
            gcard["methods"][name]["exploit"] = exploit_attack(
                runs[0], folder, floors["adversarial-full"], tools
            )  # fmt: skip
        except ValueError as exc:  # the method cannot run on the attack's scenario
            gcard["methods"][name]["exploit"] = {"error": f"cannot run: {exc}"}
        log(f"exploit {name}: {gcard['methods'][name]['exploit']}")


def exploit_attack(method: Any, out_dir: Path, floor: dict[str, float], tools: AttackTools,
            budget: str = "full", timesteps: int | None = None) -> dict[str, Any]:  # fmt: skip
    """Train a fresh attacker against ``method`` (``tools.train_attacker``: ``mas-envs attack``
    with its defaults, into ``out_dir``; resumable) and score the method's episodes under it as
    the adversarial task of ``budget`` would (``floor``: that task's graded floor). Reported
    beside a method's suite score, never in it: it costs minutes per method."""
    if tools.train_attacker is None:
        raise ValueError("--exploit needs a train_attacker (training.attack.attack_tools())")
    result = tools.train_attacker(method.source, budget, out_dir, timesteps=timesteps,
                                  progress=False, figures=False)  # fmt: skip
    per_seed = result["learned"]["per_seed"]
    sse = np.array([float(x) for x in per_seed["steady_state_error"]])
    st = np.array([float(x) for x in per_seed["settling_time"]])
    scores = 0.5 * (ramp(sse, REFERENCE["steady_state_error"], floor["steady_state_error"])
                    + ramp(st, REFERENCE["settling_time"], floor["settling_time"]))  # fmt: skip
    return {"budget": budget, "score": float(scores.mean()),
            "steady_state_error_median": float(np.median(sse)),
            "diverged": int(result["learned"]["diverged"]), "episodes": int(len(sse)),
            "attack_dir": str(out_dir)}  # fmt: skip


def _claim(folder: Path, ident: dict[str, Any], out: Path, name: str) -> None:
    """Mark ``folder`` as the episodes of ``ident`` (refused if it holds another method's)."""
    ident_file = folder / "method.json"
    if ident_file.exists() and json.loads(ident_file.read_text()) != ident:
        raise ValueError(
            f"--out {out} holds a benchmark of another {name!r} (a different run or suite); "
            "choose another --out"
        )
    write_json(ident_file, ident, newline=False)


def _floors(s: Suite, suite_hash: str, methods: list[Method], rows, thr: Thresholds,
            out: Path, tools: AttackTools | None) -> dict[str, dict[str, float]]:  # fmt: skip
    """Every task's graded floor from the zero controller's episodes: a benchmarked method's
    when it is one, else computed into ``OUT/floor/`` (and read from there on a re-run). An
    adversarial task's floor is the zero controller on the task's scenario and seeds without
    attack (``OUT/floor/<task>-no-attack.npy``): under a trained attacker doing nothing is not
    a fixed level (an injection can push an uncontrolled plant toward the reference)."""
    zero = next((m for m in methods
                 if m.kind == "controller" and m.source == FLOOR_CONTROLLER), None)  # fmt: skip
    benchmarked = zero is not None
    zero = zero or Method(FLOOR_CONTROLLER, "controller", FLOOR_CONTROLLER)
    folder = out / "floor"
    if not benchmarked or any(t.kind == "adversarial" for t in s.tasks):
        folder.mkdir(parents=True, exist_ok=True)
        _claim(folder, {"suite": s.version, "suite_hash": suite_hash, "method": zero.to_dict()},
               out, FLOOR_CONTROLLER)  # fmt: skip
    floors = {}
    for t in s.tasks:
        if t.kind == "adversarial":  # doing nothing, unattacked (docs/benchmark.md, v2)
            t_rows = replace(t, name=f"{t.name}-no-attack", kind="scenario")
            data = _task_rows(t_rows, zero, thr, folder, None)
        elif benchmarked:
            data = rows[zero.name][t.name]
        else:
            data = _task_rows(t, zero, thr, folder, None, tools)
        if isinstance(data, str):
            raise ValueError(f"the {FLOOR_CONTROLLER} controller cannot run on {t.name}: {data}")
        horizon = max(t.grid().scenario(c).duration for c in range(t.grid().n_cells))
        floors[t.name] = task_floor(data, horizon, t.name)
    return floors


def _task_rows(task, method: Method, thr: Thresholds, folder: Path, bar,
               tools: AttackTools | None = None) -> np.ndarray | str:  # fmt: skip
    """The task's per-episode rows for ``method`` (from disk when already computed), or the
    reason it cannot run (every episode then counts as a failure)."""
    path = folder / f"{safe_name(task.name)}.npy"
    err = path.with_suffix(".error")
    if path.exists():
        data = np.load(path, allow_pickle=False)
    elif err.exists():
        data = err.read_text()
    else:
        grid = task.grid()
        try:
            if task.kind == "adversarial":  # every attacker of the pool in turn
                data = pool_rows(task, method, thr, tools)
            else:
                data = np.concatenate([run_chunk(grid, c, method, thr)
                                       for c in plan(grid, 1, task.seeds, 1024)])  # fmt: skip
            atomic_write(path, lambda p: np.save(p, data))
        except ValueError as exc:  # e.g. smc-paper on a graph-mode scenario
            data = f"cannot run: {exc}"
            atomic_write(err, lambda p: p.write_text(data))
    if bar is not None:
        bar.update(task.n_episodes())
    return data


def _task_entry(task, data: np.ndarray | str) -> dict[str, Any]:
    if isinstance(data, str):
        return {"success_rate": 0.0, "n_episodes": task.n_episodes(), "error": data}
    if task.kind == "adversarial":  # the figures under the pool's worst attacker
        w = worst_index(task, data[:, _COL["success"]])
        rows = data.reshape(len(task.pool), len(task.seeds), -1)[w]
        return _task_entry(replace(task, kind="scenario"), rows) | {"worst_attacker": task.pool[w]}
    return {
        "success_rate": float(data[:, _COL["success"]].mean()),
        "sse_iqm": strict_number(iqm(data[:, _COL["steady_state_error"]])),
        "settling_time_iqm": strict_number(iqm(data[:, _COL["settling_time"]])),
        "control_effort_iqm": strict_number(iqm(data[:, _COL["control_effort"]])),
        "diverged_rate": float(data[:, _COL["diverged"]].mean()),
        "n_episodes": int(len(data)),
    }


def _successes(task, data: np.ndarray | str) -> np.ndarray:
    if isinstance(data, str):
        return np.zeros(task.n_episodes())
    if task.kind == "adversarial":
        return worst(task, data[:, _COL["success"]])
    return data[:, _COL["success"]]


def scorecard(s: Suite, suite_hash: str, members: dict[str, list[Method]], rows) -> dict[str, Any]:
    """The scorecard (module docstring: score, CI, per-task figures)."""
    methods = {}
    for name, runs in members.items():
        per_run = [[_successes(t, rows[r.name][t.name]) for t in s.tasks] for r in runs]
        run_scores, score, lo, hi = method_score(per_run)  # run_scores: (runs, tasks)
        tasks = {}
        for j, t in enumerate(s.tasks):
            datas = [rows[r.name][t.name] for r in runs]
            arrays = [d for d in datas if not isinstance(d, str)]
            entry = _task_entry(t, np.concatenate(arrays) if arrays else datas[0])
            if len(runs) > 1:
                entry["success_rate"] = float(run_scores[:, j].mean())
            tasks[t.name] = entry
        methods[name] = {
            "score": score, "score_ci": [lo, hi], "runs": [r.source for r in runs],
            "kind": runs[0].kind, "tasks": tasks,
        }  # fmt: skip
    order = sorted(methods, key=lambda n: -methods[n]["score"])
    return {
        "suite": s.version,
        "suite_hash": suite_hash,
        "thresholds": s.thresholds,
        "score": "success rate (docs/model.md §12) averaged over the suite's tasks with equal "
        "weight; several runs of a method: the IQM of their scores",
        "methods": {n: methods[n] for n in order},
    }


def markdown(card: dict[str, Any], s: Suite) -> str:
    names = [t.name for t in s.tasks]
    head = "| method | score [95 % CI] | " + " | ".join(names) + " |"
    lines = [
        f"# Scorecard: suite {card['suite']}",
        "",
        f"Suite hash `{card['suite_hash'][:16]}…`. Score: {card['score']}. Per task: the "
        "success rate (no divergence, settling time ≤ 5 s, steady-state error ≤ 0.15).",
        "",
        head,
        "|" + "---|" * (len(names) + 2),
    ]
    for name, m in card["methods"].items():
        lo, hi = m["score_ci"]
        cells = [f"{m['tasks'][t]['success_rate']:.2f}" for t in names]
        lines.append(
            f"| {name} | {m['score']:.3f} [{lo:.3f}, {hi:.3f}] | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"


def _bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="ep", desc="benchmark")


__all__ = ["benchmark", "cannot_run_suite", "scorecard"]
