"""RL training (SB3): configs, the training loop, residual policies, trained runs as policies.
Evaluation (rollout, metrics, compare, sweep, benchmark, reports, plots) is
:mod:`training.evaluation`, the ``mas-envs`` command line :mod:`training.cli`."""

from __future__ import annotations


def load_policy(path, **kwargs):
    """Load a trained run (directory or ``model.zip``) as a policy; see :mod:`training.policy`."""
    from training.policy import load_policy as _load

    return _load(path, **kwargs)


__all__ = ["load_policy"]
