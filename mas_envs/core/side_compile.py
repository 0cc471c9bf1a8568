"""A cold start on both cores: the block kernel compiles in a second process.

On a first run (an empty numba cache) the env's block kernel (:func:`mas_envs.core.kernel.
_blocks`, with the right-hand side it calls) is about half of all compilation, and numba
compiles one function at a time in a process. :func:`start` runs ``python -m
mas_envs.core.side_compile`` beside the caller, which compiles that kernel into the shared
on-disk cache while the caller compiles the rest (controller laws, observation, reward). The
caller waits for it (:func:`finish`) before its first env step, which then loads the kernel
from the cache. When the kernel is already cached, when there is one CPU, or with
``MAS_ENVS_SIDE_COMPILE=0``, nothing is started and the caller compiles as before.
"""

from __future__ import annotations

import os
import subprocess
import sys

#: the environment variable that turns the side compilation off ("0")
ENV_VAR = "MAS_ENVS_SIDE_COMPILE"


def _cached(dispatcher) -> bool:
    """Whether ``dispatcher`` has an on-disk cache index (numba's ``FunctionCache``); True
    (nothing to do) when caching is unavailable."""
    try:
        return os.path.exists(dispatcher._cache._cache_file._index_path)
    except AttributeError:
        return True


def start() -> subprocess.Popen | None:
    """Start compiling the block kernel in a second process, or None when there is no need."""
    from mas_envs.core import kernel

    if os.environ.get(ENV_VAR) == "0" or (os.cpu_count() or 1) < 2 or _cached(kernel._blocks):
        return None
    return subprocess.Popen(
        [sys.executable, "-m", "mas_envs.core.side_compile"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip


def finish(proc: subprocess.Popen | None, cancel: bool = False) -> None:
    """Wait for :func:`start`'s process (``cancel``: stop it). If it failed, the caller's
    first step compiles the kernel itself."""
    if proc is None:
        return
    if cancel:
        proc.kill()
    proc.wait()


if __name__ == "__main__":
    from mas_envs.core import kernel

    kernel.warm_up()
