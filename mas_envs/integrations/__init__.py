"""Adapters for optional libraries, each needing its extra: :mod:`~mas_envs.integrations.vec_env`
(the SB3 ``VecEnv``, ``train``), :mod:`~mas_envs.integrations.torchrl_env` (TorchRL,
``clients``) and :mod:`~mas_envs.integrations.benchmarl` (BenchMARL, ``clients``). Nothing
else in :mod:`mas_envs` imports torch; ``import mas_envs`` loads none of these."""
