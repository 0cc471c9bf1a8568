"""The SB3 model of a :class:`~training.config.TrainConfig`: one constructor for training,
resuming and loading a run (:func:`training.run_dir.load_model`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from training.config import ALGOS, RECURRENT, TrainConfig

#: the initial mean of an attacker's jam action (jam while > 0): off
JAM_PRIOR = -1.0


def jam_off_at_start(model: Any) -> None:
    """Start a fresh attacker with its jam off (the mean of its third action at
    :data:`JAM_PRIOR`): an attacker that explores the jam from a mean of 0 spends its duty in
    the first seconds and does not find the late jam that the scripted grid does
    (docs/adversary.md)."""
    import torch

    with torch.no_grad():
        model.policy.action_net.bias[2] = JAM_PRIOR


def zero_correction_at_start(model: Any) -> None:
    """Start an attacker that corrects a base attack (``attacker_base``) with a mean action of
    exactly 0 (the output layer's weights and bias zeroed): untrained, it *is* its base."""
    import torch

    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()


def build_model(cfg: TrainConfig, venv: Any, tb_dir: Path | None) -> Any:
    """A fresh ``cfg.algo`` model on ``venv`` (TensorBoard logs in ``tb_dir`` if given)."""
    algo = ALGOS[cfg.learner]
    policy = "MlpLstmPolicy" if cfg.algo in RECURRENT else "MlpPolicy"
    common = dict(policy=policy, env=venv, learning_rate=cfg.learning_rate, gamma=cfg.gamma, seed=cfg.seed,
                  device=cfg.device, verbose=0, tensorboard_log=str(tb_dir) if tb_dir else None)  # fmt: skip
    if cfg.algo == "ppo" or cfg.algo in RECURRENT:
        policy_kwargs: dict[str, Any] = {
            "net_arch": list(cfg.net_arch),
            "log_std_init": cfg.log_std_init,
        }
        if cfg.algo in RECURRENT:
            policy_kwargs["lstm_hidden_size"] = cfg.lstm_hidden_size
        sde = {"use_sde": True, "sde_sample_freq": cfg.sde_sample_freq} if cfg.use_sde else {}
        model = algo(**common, n_steps=cfg.n_steps, batch_size=cfg.batch_size,
                     n_epochs=cfg.n_epochs, gae_lambda=cfg.gae_lambda, ent_coef=cfg.ent_coef,
                     clip_range=cfg.clip_range, policy_kwargs=policy_kwargs, **sde)  # fmt: skip
        if cfg.attacker and cfg.attacker_base:  # the correction of a base attack starts at 0
            zero_correction_at_start(model)
        elif cfg.attacker:
            jam_off_at_start(model)
        return model
    kwargs: dict[str, Any] = dict(buffer_size=cfg.buffer_size, learning_starts=cfg.learning_starts,
                                  batch_size=cfg.batch_size, train_freq=cfg.train_freq,
                                  gradient_steps=cfg.gradient_steps, tau=cfg.tau,
                                  policy_kwargs={"net_arch": list(cfg.net_arch)})  # fmt: skip
    if cfg.algo == "crossq":  # no target networks (its batch norm replaces them): no tau
        kwargs.pop("tau")
    if cfg.learner in ("sac", "tqc", "crossq"):
        kwargs["policy_kwargs"]["log_std_init"] = cfg.log_std_init
        kwargs["ent_coef"] = f"auto_{cfg.init_ent_coef}"
    layout = getattr(venv, "observation_layout", None)  # None: a spaces-only env (loading)
    if cfg.sliding_weight > 0 and layout is not None:  # training/sliding_actor.py
        from training.sliding_actor import sliding_columns, with_sliding_actor

        width = venv.observation_space.shape[0] // cfg.frame_stack
        offset = (cfg.frame_stack - 1) * width  # VecFrameStack puts the newest frame last
        algo = with_sliding_actor(algo)
        kwargs.update(sliding_weight=cfg.sliding_weight, sliding_rate=cfg.sliding_rate,
                      sliding_columns=[c + offset for c in sliding_columns(layout)],
                      sliding_cap=venv.core.scenario.reward.error_cap)  # fmt: skip
    if cfg.learner == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        dim = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(dim), cfg.action_noise * np.ones(dim))
        if cfg.action_penalty > 0:  # the penalised actor objective (training/td3_policy.py)
            from training.td3_policy import PenalisedTD3Policy

            common["policy"] = PenalisedTD3Policy
            kwargs["policy_kwargs"]["action_penalty"] = cfg.action_penalty
    return algo(**common, **kwargs)
