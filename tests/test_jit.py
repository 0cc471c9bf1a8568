"""The compile notice (mas_envs.core.jit.compile_notice): said once a first call is slow, never
when it returns quickly (a warm start loads the kernels from the on-disk cache)."""

from __future__ import annotations

import time

from mas_envs.core.jit import compile_notice


def test_notice_is_said_once_when_the_block_is_slow():
    said: list[str] = []
    with compile_notice(said.append, after=0.05):
        time.sleep(0.5)  # 10x the threshold
    assert said == ["compiling kernels (first run only)…"]


def test_no_notice_when_the_block_returns_quickly():
    said: list[str] = []
    with compile_notice(said.append, after=5.0):
        pass
    time.sleep(0.1)  # a cancelled timer never fires
    assert said == []
