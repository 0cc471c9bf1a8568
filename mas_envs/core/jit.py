"""The numba settings and the serial / parallel dispatch, in one place for every kernel.

``JIT`` is the keyword set every compiled function starts from (cached on disk, no GIL,
numpy's error model: a division by zero gives inf/NaN like numpy, not an exception);
``JIT_INLINE`` adds ``inline="always"`` for the small helpers inlined at their call sites
(windows, plant terms, fast sin/cos, observation fields). Every compiled function of
the project (env kernels, controller laws, observation and reward passes) uses one of the two.
:func:`dispatch` picks the parallel build only
when the batch is large enough to pay for the threads. :func:`plain` is how a parameter table
(a ``NamedTuple``) crosses into a compiled call.

A pitfall when editing the kernels: numba's on-disk cache checks only the source file of the
function it caches, not the modules of the functions it inlines or calls. After changing a
helper in another module (say ``controllers/_basis_kernel.py``), the cached entries of its
callers (``controllers/_kernels.py``) still hold the old code. Run with a fresh
``NUMBA_CACHE_DIR``, or delete the ``*.nbi`` / ``*.nbc`` files in ``__pycache__``, before
measuring or testing such a change. An installed release is not affected: every file is new.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

JIT = dict(cache=True, nogil=True, error_model="numpy")
JIT_INLINE = dict(JIT, inline="always")

#: batches of at least this many envs run the threaded builds (env kernel and controllers):
#: two blocks of the env kernel (mas_envs.core.kernel.BLOCK = 256); below it a thread launch
#: costs more than it saves on these 2-core machines
PARALLEL_MIN_ENVS = 512


def dispatch(serial: Callable, parallel: Callable, n_envs: int) -> Callable:
    """``parallel`` for a batch of at least :data:`PARALLEL_MIN_ENVS` envs, else ``serial``
    (read at call time, so a test or benchmark can move the threshold)."""
    return parallel if n_envs >= PARALLEL_MIN_ENVS else serial  # the module global, now


def plain(table: tuple) -> tuple:
    """A ``NamedTuple`` parameter table as a plain tuple, the form the compiled entry points
    take (they rebuild the named form as their first line, e.g. ``p = SlotParams(*slots)``,
    which costs nothing compiled). numba types a named tuple argument field by field in Python
    at every call, a plain one in C: 2.9 against 0.8 µs per call for the 10 scalars of
    :class:`~mas_envs.core.reward.RewardParams` (measured on one E = 1 step's arguments)."""
    return tuple(table)


@contextmanager
def compile_notice(log: Callable[[str], None] = print, after: float = 1.0) -> Iterator[None]:
    """Around a first call of the kernels: says "compiling kernels (first run only)…" once
    the block has taken ``after`` seconds (a warm start loads them from the on-disk cache
    well within that, so only a cold start prints it)."""
    timer = threading.Timer(after, log, args=("compiling kernels (first run only)…",))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
