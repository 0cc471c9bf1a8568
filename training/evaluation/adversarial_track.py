"""The adversarial track of the benchmark (docs/benchmark.md, "Suite v2"): a method against a
frozen pool of trained attackers, scored by the worst of them.

An ``adversarial`` task names a budget (:mod:`mas_envs.adversary.budget`) and a pool of attacker
runs (``mas-envs attack``'s ``DIR/attacker``, committed under ``examples/attacks/``). Every
attacker of the pool is played against the method on the task's scenario and seeds through
:func:`training.attacker.run_attack` (the channels, budget enforcement and metrics of
``mas-envs attack``). The task's rows are every attacker's episodes, attacker by attacker
(:data:`~training.evaluation.metrics.COLUMNS`); its score — binary or graded — is that of the
attacker under which the method scores lowest (:func:`worst`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from training.evaluation.chunks import Thresholds, success
from training.evaluation.metrics import COLUMNS

#: where the pool's paths are read from: the repository the package is installed from
ROOT = Path(__file__).resolve().parents[2]


def pool_path(rel: str) -> Path:
    """An attacker of a pool (a path relative to the repository root), checked to exist."""
    path = ROOT / rel
    if not (path / "model.zip").is_file():
        raise FileNotFoundError(
            f"attacker {rel} of the adversarial track is missing under {ROOT} (the pool ships "
            "with the repository, examples/attacks/)"
        )
    return path


def pool_digest(pool: tuple[str, ...]) -> list[str]:
    """The SHA-256 of every attacker's ``model.zip`` (the suite's hash covers the pool)."""
    return [hashlib.sha256((pool_path(p) / "model.zip").read_bytes()).hexdigest() for p in pool]


@dataclass(frozen=True)
class AttackTools:
    """What the adversarial track needs from the layer above the evaluation (the benchmark's
    caller passes it; ``training.attack.attack_tools()`` gives the project's):
    ``load_attacker(path) -> attacker policy`` (``training.load_policy``) and, for
    ``--exploit``, ``train_attacker(defender, budget, out, ...) -> attack.json``'s content
    (``training.attack.attack``)."""

    load_attacker: Callable[[Path], Any]
    train_attacker: Callable[..., dict] | None = None


def pool_rows(task: Any, method: Any, thr: Thresholds, tools: AttackTools) -> np.ndarray:
    """``(len(pool) · len(seeds), len(COLUMNS))``: the method's episodes under each attacker
    of ``task.pool`` in turn (a ``ValueError`` when the method cannot run on the scenario)."""
    from training.evaluation.attack_runs import run_attack

    defender = method.source  # a controller's name, a run directory or module:function
    sc = task.scenario()
    out = []
    for rel in task.pool:
        attacker = tools.load_attacker(pool_path(rel))
        m = run_attack(attacker, defender, task.budget, sc, list(task.seeds),
                       attacker.decision_interval, "steady")  # fmt: skip
        rows = np.full((len(task.seeds), len(COLUMNS)), np.nan)
        for j, col in enumerate(COLUMNS[:-1]):
            if col in m:
                rows[:, j] = np.asarray(m[col], float)
        rows[:, COLUMNS.index("diverged")] = np.asarray(m["diverged"], float)
        rows[:, -1] = success(rows, thr)
        out.append(rows)
    return np.concatenate(out)


def per_attacker(task: Any, values: np.ndarray) -> np.ndarray:
    """``(A · S,)`` per-episode values as ``(A, S)``, one row per attacker of the pool."""
    return np.asarray(values).reshape(len(task.pool), len(task.seeds))


def worst_index(task: Any, values: np.ndarray) -> int:
    """The index in ``task.pool`` of the attacker whose episodes have the lowest mean value."""
    return int(np.argmin(per_attacker(task, values).mean(axis=1)))


def worst(task: Any, values: np.ndarray) -> np.ndarray:
    """The ``(S,)`` episode values (scores, successes) of the attacker with the lowest mean."""
    return per_attacker(task, values)[worst_index(task, values)]


def worst_attacker(task: Any, values: np.ndarray) -> str:
    """The pool entry whose episodes :func:`worst` returns."""
    return task.pool[worst_index(task, values)]


__all__ = ["AttackTools", "per_attacker", "pool_digest", "pool_path", "pool_rows", "worst",
           "worst_attacker", "worst_index"]  # fmt: skip
