"""mas_envs.core.side_compile: on an empty numba cache the block kernel compiles in a second
process, and the caller's first step then loads it from the cache instead of compiling it."""

import json
import os
import subprocess
import sys

import pytest

from mas_envs.core import side_compile

CHILD = r"""
import json, numpy as np, mas_envs
from mas_envs.core import kernel, side_compile
before = side_compile._cached(kernel._blocks)
proc = side_compile.start()
started = proc is not None
side_compile.finish(proc)
core = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 3)
core.reset(seeds=[0, 1, 2])
core.step(np.zeros((3, core.n_agents)))
stats = kernel._blocks.stats
again = side_compile.start()  # cached now: nothing to start
print(json.dumps({"cached_before": before, "started": started, "rc": proc.returncode,
                  "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
                  "again": again is not None}))
"""


@pytest.mark.slow  # compiles the block kernel from an empty cache (about 15 s)
def test_a_cold_start_compiles_the_block_kernel_aside(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop(side_compile.ENV_VAR, None)
    res = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                         check=True, timeout=600)  # fmt: skip
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out == {"cached_before": False, "started": True, "rc": 0, "hits": 1, "misses": 0,
                   "again": False}  # fmt: skip


def test_nothing_is_started_when_turned_off_or_cached(monkeypatch):
    from mas_envs.core import kernel

    kernel.warm_up()  # cached on disk from here on
    assert side_compile._cached(kernel._blocks)
    assert side_compile.start() is None
    monkeypatch.setattr(side_compile, "_cached", lambda d: False)
    monkeypatch.setenv(side_compile.ENV_VAR, "0")
    assert side_compile.start() is None
    side_compile.finish(None)  # nothing to wait for


def test_a_cancelled_side_compile_is_stopped(monkeypatch):
    monkeypatch.setattr(side_compile, "_cached", lambda d: False)
    monkeypatch.delenv(side_compile.ENV_VAR, raising=False)
    proc = side_compile.start()
    assert proc is not None
    side_compile.finish(proc, cancel=True)
    assert proc.returncode is not None and proc.returncode != 0  # killed, not finished
