"""The numba settings and the serial / parallel dispatch, in one place for every kernel.

``JIT`` is the keyword set of every compiled function (cached on disk, no GIL, numpy's error
model: a division by zero gives inf/NaN like numpy, not an exception). :func:`dispatch` picks
the parallel build only when the batch is large enough to pay for the threads.
"""

from __future__ import annotations

from collections.abc import Callable

JIT = dict(cache=True, nogil=True, error_model="numpy")

#: batches of at least this many envs run the threaded builds (env kernel and controllers):
#: two blocks of the env kernel (mas_envs.core.kernel.BLOCK = 256); below it a thread launch
#: costs more than it saves on these 2-core machines
PARALLEL_MIN_ENVS = 512


def dispatch(serial: Callable, parallel: Callable, n_envs: int) -> Callable:
    """``parallel`` for a batch of at least :data:`PARALLEL_MIN_ENVS` envs, else ``serial``
    (read at call time, so a test or benchmark can move the threshold)."""
    import mas_envs.core.jit as self

    return parallel if n_envs >= self.PARALLEL_MIN_ENVS else serial
