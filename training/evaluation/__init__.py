"""Evaluation: every policy — analytic controller, trained run or any callable — on the same
scenarios, seeds and metrics (docs/model.md §7). The layer above ``controllers`` and below the
rest of :mod:`training`: it builds controllers by name and takes every other policy as an
object (or an :class:`~training.evaluation.methods.Method` that builds it); it imports no
``training`` module outside ``training.evaluation``, and no torch.

- :mod:`~training.evaluation.episodes` starts, drives and records batches of episodes;
- :mod:`~training.evaluation.rollout` runs a policy over seeds
  (:class:`~training.evaluation.rollout.Rollout`);
- :mod:`~training.evaluation.metrics` the §7 metrics (pure numpy) and the reported columns;
- :mod:`~training.evaluation.methods` what an evaluation runs: controllers by name, policies;
- :mod:`~training.evaluation.compare` ``mas-envs compare`` (tables, figures, recorded runs);
- :mod:`~training.evaluation.sweep` ``mas-envs sweep`` (robustness maps), with
  :mod:`~training.evaluation.grid`, :mod:`~training.evaluation.chunks` and
  :mod:`~training.evaluation.ray_backend`;
- :mod:`~training.evaluation.benchmark` ``mas-envs benchmark`` on a frozen
  :mod:`~training.evaluation.suite`, its graded scores in :mod:`~training.evaluation.graded`;
- :mod:`~training.evaluation.report` ``mas-envs report`` (IQM and bootstrap CIs over training
  seeds);
- :mod:`~training.evaluation.plots`, :mod:`~training.evaluation.simulate`,
  :mod:`~training.evaluation.stats`, :mod:`~training.evaluation.budget` (work bounds).
"""
