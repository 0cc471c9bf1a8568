"""``--backend ray``: a sweep's chunks as Ray tasks (one CPU each), bit-identical to the local
run because a chunk is computed by the same :func:`~training.evaluation.chunks.run_chunk`
(:func:`~training.evaluation.workers.chunk_on_one_core`, as in a local worker)."""

from __future__ import annotations

from training.evaluation.grid import SweepError
from training.evaluation.workers import chunk_on_one_core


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
    task = ray.remote(num_cpus=1)(chunk_on_one_core)  # a task per CPU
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
