"""Versioned public entry point, PettingZoo's convention: ``from mas_envs import
leader_follower_v0``; ``leader_follower_v0.env()`` is the AEC env (agents act in turn, built by
PettingZoo's ``parallel_to_aec``), ``parallel_env()`` the parallel one, ``raw_env`` its class."""

from __future__ import annotations

from typing import Any

from mas_envs.envs.parallel import LeaderFollowerParallelEnv, parallel_env


def env(*args: Any, **kwargs: Any):
    """The AEC form of :func:`parallel_env` (same arguments)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(*args, **kwargs))


raw_env = LeaderFollowerParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]
