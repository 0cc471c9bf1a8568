"""The best attacker of a training: every checkpoint of one or more attacker runs (the
untrained policies included) played against the defender on :data:`SELECTION_SEEDS`, the
strongest installed as a run directory of its own (``mas-envs attack --keep-best``; with
``--base both`` over a run from scratch and one from the strongest scripted attack).

PPO's updates against a defender do not always make the attacker stronger: with one noisy
team outcome per episode, its damage can fall from one checkpoint to the next
(docs/adversary.md). Choosing the strongest checkpoint on seeds that neither training nor the
evaluation uses keeps what the training found. The selected directory is an ordinary run:
the training run's ``config.yaml``, its ``meta.json`` with the selected step count, and the
checkpoint's model and normalisation statistics; ``selection.json`` records every candidate's
median team SSE.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.files import write_json
from training.evaluation.attack_runs import run_attack
from training.run_dir import read_meta

#: the seeds a checkpoint is chosen on: disjoint from the evaluation seeds of ``mas-envs
#: attack`` (10 000 on) and from training, whose episodes draw from the envs' own streams
SELECTION_SEEDS = tuple(range(1000, 1008))


def candidates(train_dir: Path) -> list[tuple[int, Path, Path]]:
    """``(num_timesteps, model, normalize)`` of every complete checkpoint of ``train_dir`` and
    of its final model, by step count (one per step count)."""
    found: dict[int, tuple[Path, Path]] = {}
    for marker in sorted((train_dir / "checkpoints").glob("ckpt_*.json")):
        m = json.loads(marker.read_text())
        d = train_dir / "checkpoints"
        found[int(m["num_timesteps"])] = (d / m["model"], d / m["normalize"])
    final = int(read_meta(train_dir)["num_timesteps"])
    found[final] = (train_dir / "model.zip", train_dir / "normalize.npz")
    return [(n, *found[n]) for n in sorted(found)]


def install(train_dir: Path, model: Path, stats: Path, steps: int, dest: Path) -> Path:
    """``dest``: a run directory of ``train_dir``'s configuration with ``model`` and ``stats``
    at ``steps`` agent-steps (written beside, then renamed into place)."""
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in ("config.yaml", ".mas-envs-output.json"):
        if (train_dir / name).exists():
            shutil.copy2(train_dir / name, tmp / name)
    meta = read_meta(train_dir) | {"num_timesteps": int(steps), "complete": True}
    write_json(tmp / "meta.json", meta)
    shutil.copy2(model, tmp / "model.zip")
    shutil.copy2(stats, tmp / "normalize.npz")
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    return dest


def select_attacker(train_dirs: list[Path], dest: Path, defender: Any, budget: Any,
                    scenario: Any, decision_interval: int,
                    **overrides: Any) -> dict[str, Any]:  # fmt: skip
    """Install the strongest candidate of the runs ``train_dirs`` as ``dest`` (module
    docstring); returns ``{"selected": "RUN:n", "candidates": {"RUN:n": median team SSE},
    "diverged": {"RUN:n": divergences}}`` (also ``dest / selection.json``; a divergence counts
    as infinite, and between two infinite medians the one with more divergences wins)."""
    from training.policy import load_policy

    record = dest / "selection.json"
    if record.exists():
        return json.loads(record.read_text())
    scratch = dest.with_name(dest.name + ".candidate")
    scores: dict[str, float] = {}
    diverged: dict[str, int] = {}
    where: dict[str, tuple[Path, Path, Path, int]] = {}
    for run in train_dirs:
        for steps, model, stats in candidates(run):
            label = f"{run.name}:{steps}"
            where[label] = (run, model, stats, steps)
            pol = load_policy(install(run, model, stats, steps, scratch))
            m = run_attack(pol, defender, budget, scenario, list(SELECTION_SEEDS),
                           decision_interval, **overrides)  # fmt: skip
            sse = np.where(m["diverged"], np.inf, m["steady_state_error"])
            scores[label] = float(np.median(sse))
            diverged[label] = int(np.count_nonzero(m["diverged"]))
    shutil.rmtree(scratch, ignore_errors=True)
    # the larger median SSE; on a tie (two medians of divergences) more divergences; then the
    # later candidate (the longer training, the later run)
    order = list(scores)
    best = max(order, key=lambda c: (scores[c], diverged[c], order.index(c)))
    install(*where[best], dest)
    out = {"selected": best, "seeds": list(SELECTION_SEEDS), "candidates": scores,
           "diverged": diverged}  # fmt: skip
    write_json(record, out)
    return out
