"""``mas-envs sweep``: robustness maps — every controller over a grid of fault × attack severities.

Every cell × seed × method is one episode with the §7 metrics of docs/model.md (the same
numbers ``mas-envs compare`` reports for that cell's scenario and seed). Cells that differ only
in fault, attack or initial-state parameters share one batched core (per-env parameter rows,
:meth:`mas_envs.BatchedCore.from_scenarios`), so a whole grid runs as a few large batches.

Work is cut into chunks (one method, at most ``chunk_size`` episodes of one core); each chunk's
metrics are written atomically to ``OUT/chunks/`` as soon as they exist. A sweep re-run with the
same arguments skips the chunks on disk, so an interrupted sweep continues where it stopped and
ends with exactly the files an uninterrupted run writes. Chunks run locally (``backend="local"``:
in this process, or in ``workers`` processes — ``mas-envs sweep`` uses one per CPU when there
is enough work, :mod:`training.evaluation.workers`) or as Ray tasks (``backend="ray"``); the files are
bit-identical either way, since a chunk is computed the same way wherever it runs.
docs/robustness.md shows the maps and the commands that made them.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.batched import BatchedCore
from mas_envs.config.validation import check_integer
from mas_envs.files import (
    atomic_write,
    check_out_dir,
    json_text,
    write_json,
    write_manifest,
)
from mas_envs.sharing import shared_part
from training.evaluation.budget import check_episodes
from training.evaluation.chunks import Chunk, Thresholds, plan, run_chunk
from training.evaluation.episodes import build_policy
from training.evaluation.grid import Axis, Grid, SweepError
from training.evaluation.methods import Method, policy_of, resolve
from training.evaluation.metrics import COLUMNS, check_horizon
from training.evaluation.ray_backend import connect, run_on_ray
from training.evaluation.workers import default_workers, run_in_workers

FORMAT = "mas-envs-sweep/1"
DEFAULT_CONTROLLERS = ("adaptive-fuzzy", "adaptive-fuzzy-nussbaum", "conventional", "pd")
BACKENDS = ("local", "ray")


# ------------------------------------------------------------------------------ the sweep
def sweep(
    scenario: str,
    axes: Sequence[str | Axis],
    controllers: Sequence[str] = DEFAULT_CONTROLLERS,
    policies: Sequence[str] = (),
    seeds: int = 10,
    out_dir: str | Path = "results/sweep",
    random_init: bool = False,
    thresholds: Thresholds | None = None,
    backend: str = "local",
    address: str | None = None,
    chunk_size: int = 1024,
    workers: int | None = 1,
    diff: tuple[str, str] | None = None,
    figures: bool = True,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run (or continue) a sweep into ``out_dir``; returns the ``sweep.json`` content.

    ``axes``: ``"PATH=LO:HI:N"`` / ``"PATH=v1,v2,..."`` strings or :class:`Axis`; one or two
    make a line plot or a map, more go to the data files only. ``seeds`` K: seeds 0…K-1 in
    every cell. ``workers``: local processes (1, the default: this process; None: one per CPU
    when at least two chunks and :data:`training.evaluation.workers.MIN_EPISODES` episodes are to run,
    else 1; more than one from a script only under ``if __name__ == "__main__":``).
    ``diff``: the two methods of the difference map (default: the first learned
    policy against the first controller, else the first two methods).
    """
    # ---- validate everything before computing or writing anything
    out = check_out_dir(out_dir, "sweep", replace=False)
    check_integer("seeds", seeds, 1, "seeds 0..K-1", SweepError)
    check_integer("chunk_size", chunk_size, 1, error=SweepError)
    if workers is not None:
        check_integer("workers", workers, 1, "1 = this process", SweepError)
    if backend != "local" and workers not in (None, 1):
        raise SweepError("workers is for --backend local (Ray places its own tasks)")
    if backend not in BACKENDS:
        raise SweepError(f"backend {backend!r} is not one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise SweepError("--address is for --backend ray")
    thr = thresholds or Thresholds()
    grid = Grid(scenario, [a if isinstance(a, Axis) else Axis.parse(a) for a in axes],
                random_init=random_init)  # fmt: skip
    methods = _methods(controllers, policies, grid)
    names = [m.name for m in methods]
    diff = _diff_pair(diff, methods)
    check_episodes(grid.n_cells * seeds * len(methods), f"this sweep ({grid.n_cells:,} cells x "
                   f"{seeds:,} seeds x {len(methods)} methods)")  # fmt: skip
    shortest = min(range(grid.n_cells), key=lambda c: grid.scenario(c).duration)
    check_horizon(grid.scenario(shortest).duration, f"sweep cell {shortest} of {grid.base.name}")
    seed_list = list(range(seeds))
    chunks = plan(grid, len(methods), seed_list, chunk_size)
    ray = connect(address) if backend == "ray" else None  # the extra is there, or a clear error
    manifest = _canonical({
        "format": FORMAT,
        "scenario": grid.base.to_dict(),
        "axes": [a.to_dict() for a in grid.axes],
        "methods": [m.to_dict() for m in methods],
        "seeds": seed_list,
        "random_init": bool(random_init),
        "thresholds": asdict(thr),
        "chunk_size": chunk_size,
    })  # fmt: skip
    chunk_dir = out / "chunks"
    _check_same_sweep(out, manifest)

    # ---- run the chunks not yet on disk
    out.mkdir(parents=True, exist_ok=True)
    write_manifest(out, "sweep")
    chunk_dir.mkdir(exist_ok=True)
    atomic_write(chunk_dir / "manifest.json", lambda p: p.write_text(json_text(manifest)))
    todo = [c for c in chunks if not (chunk_dir / c.file_name(methods)).exists()]
    n_eps = sum(len(c.cells) for c in chunks)
    if len(todo) < len(chunks):
        log(f"sweep: {len(chunks) - len(todo)} of {len(chunks)} chunks already in {chunk_dir}")
    bar = _bar(n_eps, n_eps - sum(len(c.cells) for c in todo), progress)

    def save(chunk: Chunk, rows: np.ndarray) -> None:
        atomic_write(chunk_dir / chunk.file_name(methods), lambda p: np.save(p, rows))
        if bar is not None:
            bar.update(len(chunk.cells))

    try:
        n_workers = min(default_workers(todo) if workers is None else workers, len(todo))
        if ray is None and n_workers > 1:
            run_in_workers(n_workers, grid, todo, methods, thr, save)
        elif ray is None:
            for chunk in todo:
                save(chunk, run_chunk(grid, chunk, methods[chunk.method], thr))
        else:
            run_on_ray(ray, grid, todo, methods, thr, save)
    except KeyboardInterrupt:
        left = sum(1 for c in chunks if not (chunk_dir / c.file_name(methods)).exists())
        log(f"sweep interrupted: {len(chunks) - left} of {len(chunks)} chunks are in "
            f"{chunk_dir}; run the same command again to finish the other {left}")  # fmt: skip
        raise
    finally:
        if bar is not None:
            bar.close()

    # ---- assemble: results[method, cell, seed, column]
    results = np.empty((len(methods), grid.n_cells, seeds, len(COLUMNS)))
    for chunk in chunks:
        rows = np.load(chunk_dir / chunk.file_name(methods))
        for (cell, seed), row in zip(zip(chunk.cells, chunk.seeds), rows):
            results[chunk.method, cell, seed] = row
    from training.evaluation import sweep_report as rep

    data = {
        "format": FORMAT,
        "arguments": manifest,
        "versions": _versions(),
        "grid": {"axes": [a.to_dict() for a in grid.axes], "shape": list(grid.shape)},
        "methods": names,
        "columns": list(COLUMNS),
        "aggregates": {n: rep.aggregates(results[i], grid, thr) for i, n in enumerate(names)},
        "summary": {n: rep.summary(results[i], grid, thr) for i, n in enumerate(names)},
        "difference": list(diff) if diff else None,
    }
    atomic_write(out / "sweep.csv", lambda p: rep.write_csv(p, results, grid, names))
    atomic_write(out / "summary.md", lambda p: p.write_text(rep.markdown(data, grid)))
    if figures:
        data["figures"] = rep.figures(results, grid, names, thr, diff, out / "figures")
    write_json(out / "sweep.json", data)
    log(f"wrote {out / 'sweep.csv'}, sweep.json, summary.md and figures/ in {out}")
    return data


def _methods(controllers: Sequence[str], policies: Sequence[Any], grid: Grid) -> list[Method]:
    """The sweep's methods (:func:`training.evaluation.methods.resolve`), each tried on one env of every
    core of the grid: a method that cannot run on a cell fails now, before any work."""
    try:
        methods = resolve(controllers, policies, "sweep")
    except ValueError as exc:  # the did-you-mean message
        raise SweepError(str(exc)) from None
    # every method must run on every core of the grid: find out now, on one env
    for sc in {json.dumps(shared_part(grid.scenario(c)), sort_keys=True, default=str):
               grid.scenario(c) for c in range(grid.n_cells)}.values():  # fmt: skip
        core = BatchedCore(sc, 1)
        for m in methods:
            error = cannot_run(m, core)
            if error:
                raise SweepError(error)
    return methods


def cannot_run(m: Method, core: BatchedCore) -> str | None:
    """Why method ``m`` cannot act on one env of ``core`` (one line), or None if it can."""
    try:
        pol = build_policy(policy_of(m), core, None)
        pol.act_batch(core.reset(seeds=[0]))
    except (ValueError, TypeError, KeyError) as exc:
        return f"{m.kind} {m.name} cannot run on {core.scenario.name}: {exc}"
    return None


def _diff_pair(diff, methods: list[Method]) -> tuple[str, str] | None:
    names = [m.name for m in methods]
    if diff:
        a, b = diff
        for n in (a, b):
            if n not in names:
                raise SweepError(f"--diff {n!r} is not a swept method ({', '.join(names)})")
        return (a, b)
    learned = [m.name for m in methods if m.kind == "policy"]
    ctls = [m.name for m in methods if m.kind == "controller"]
    if learned and ctls:
        return (learned[0], ctls[0])
    return (names[0], names[1]) if len(names) > 1 else None


def _check_same_sweep(out: Path, manifest: dict) -> None:
    """An earlier sweep in ``out`` (:func:`check_out_dir` made sure it is one) must be this very
    sweep; then it is continued."""
    path = out / "chunks" / "manifest.json"
    if not path.exists():
        return  # new, empty, or stopped before its first chunk
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        raise SweepError(
            f"--out {out}: {path} is damaged; choose an empty or new directory"
        ) from None
    if old != manifest:
        differ = [k for k in manifest if old.get(k) != manifest[k]] or ["format"]
        raise SweepError(
            f"--out {out} holds a different sweep (it differs in {', '.join(differ)}); choose "
            "another --out, or re-run with that sweep's arguments to continue it"
        )


def _bar(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="episode", desc="sweep", smoothing=0.1)


def _versions() -> dict[str, str]:
    from importlib.metadata import version

    import numba

    return {"mas-envs": version("mas-envs"), "numpy": np.__version__, "numba": numba.__version__,
            "python": platform.python_version()}  # fmt: skip


def _canonical(data: dict) -> dict:
    """``data`` as it reads back from its JSON (tuples as lists, ``inf`` as ``"inf"``)."""
    return json.loads(json_text(data))
