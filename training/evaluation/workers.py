"""A local sweep's chunks in worker processes, one per CPU (``sweep(workers=W)``).

One process steps a chunk's batched core with numba's threads, but the adaptive laws and the
rollout loop run on one thread, so the second core idles while they run. Chunks are
independent: ``W`` processes, each on one numba thread, run ``W`` chunks at a time. Each chunk
is computed by the same :func:`~training.evaluation.chunks.run_chunk` as in-process and on Ray, so the
files are bit-identical (tests/test_sweep.py). The parent saves each chunk as it arrives, so
an interrupted sweep keeps every finished chunk, as in-process.

Workers are started with ``spawn`` (a fork would copy numba's thread pool in whatever state
it is in), with ``NUMBA_NUM_THREADS`` and ``OMP_NUM_THREADS`` at 1 from their start, so that
no second thread of one worker competes with the other worker for its core. They
ignore SIGINT: Ctrl-C reaches the parent, which stops them. ``spawn`` imports the caller's
``__main__`` module in every worker, so a script that sweeps with ``workers > 1`` must do it
under ``if __name__ == "__main__":`` (``mas-envs sweep`` does); the Python API's default is
therefore one process.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import numpy as np

from training.evaluation.chunks import Chunk, Thresholds, run_chunk
from training.evaluation.grid import Grid
from training.evaluation.methods import Method

#: below this many episodes to run, a sweep stays in its own process: starting two workers
#: (imports, loading the compiled kernels) took about 2 s on the project's 2-core machine,
#: against about 10 s for a chunk of 1024 episodes of 20 s
MIN_EPISODES = 1024


def chunk_on_one_core(grid: Grid, chunk: Chunk, method: Method, thr: Thresholds) -> np.ndarray:
    """:func:`run_chunk` on one numba thread (a worker or a Ray task has one CPU)."""
    import numba

    numba.set_num_threads(1)
    return run_chunk(grid, chunk, method, thr)


def default_workers(todo: Sequence[Chunk]) -> int:
    """One worker per CPU when there are two chunks or more and at least
    :data:`MIN_EPISODES` episodes to run; else 1 (in this process)."""
    cpus = os.cpu_count() or 1
    if len(todo) < 2 or sum(len(c.cells) for c in todo) < MIN_EPISODES:
        return 1
    return min(cpus, len(todo))


#: the environment a worker starts with: one thread for numba and for OpenMP
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


@contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """``os.environ`` updated with ``values`` inside the block, restored after it."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _task(args: tuple) -> tuple[int, np.ndarray]:
    index, grid, chunk, method, thr = args
    return index, chunk_on_one_core(grid, chunk, method, thr)


def run_in_workers(
    workers: int, grid: Grid, todo: Sequence[Chunk], methods: Sequence[Method],
    thr: Thresholds, save: Callable[[Chunk, np.ndarray], None],
) -> None:  # fmt: skip
    """Run ``todo`` in ``workers`` processes; ``save(chunk, rows)`` each as it finishes."""
    ctx = multiprocessing.get_context("spawn")
    tasks = [(i, grid, c, methods[c.method], thr) for i, c in enumerate(todo)]
    with _environment(WORKER_ENV):  # the workers are spawned here, with this environment
        pool = ctx.Pool(workers, initializer=_ignore_sigint)
    try:
        for index, rows in pool.imap_unordered(_task, tasks):
            save(todo[index], rows)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
