"""The numba settings and the serial / parallel dispatch, in one place for every kernel.

``JIT`` is the keyword set of every compiled function (cached on disk, no GIL, numpy's error
model: a division by zero gives inf/NaN like numpy, not an exception). :func:`dispatch` picks
the parallel build only when the batch is large enough to pay for the threads.
"""

from __future__ import annotations

from collections.abc import Callable

JIT = dict(cache=True, nogil=True, error_model="numpy")


def dispatch(serial: Callable, parallel: Callable, large: bool) -> Callable:
    """``parallel`` for a large batch (as the caller measures it), else ``serial``."""
    return parallel if large else serial
