"""Versioned public entry point (PettingZoo convention): ``from mas_envs import leader_follower_v0``."""

from mas_envs.envs.parallel import LeaderFollowerParallelEnv, parallel_env

env = parallel_env
raw_env = LeaderFollowerParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]
