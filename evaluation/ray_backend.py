"""``--backend ray``: a sweep's chunks as Ray tasks (one CPU each), bit-identical to the local
run because a chunk is computed by the same :func:`~evaluation.chunks.run_chunk`."""

from __future__ import annotations

import numpy as np

from evaluation.chunks import Chunk, Thresholds, run_chunk
from evaluation.grid import Grid, SweepError
from evaluation.methods import Method


def _ray_chunk(grid: Grid, chunk: Chunk, method: Method, thr: Thresholds) -> np.ndarray:
    import numba

    numba.set_num_threads(1)  # one core per task: Ray runs a task per CPU
    return run_chunk(grid, chunk, method, thr)


def connect(address: str | None):
    """The ``ray`` module, connected to ``address`` (default: a local Ray)."""
    try:
        import ray
    except ImportError:
        raise SweepError(
            '--backend ray needs Ray, the optional extra "ray": pip install -e ".[ray]"'
        ) from None
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    return ray


def run_on_ray(ray, grid, todo, methods, thr, save) -> None:
    """Run the chunks ``todo`` as Ray tasks; ``save(chunk, rows)`` each as it finishes."""
    task = ray.remote(num_cpus=1)(_ray_chunk)
    grid_ref, thr_ref = ray.put(grid), ray.put(thr)
    pending = {task.remote(grid_ref, c, methods[c.method], thr_ref): c for c in todo}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                save(pending.pop(ref), ray.get(ref))
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
