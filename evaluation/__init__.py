"""Evaluation: every policy — analytic controller, trained run or any callable — on the same
scenarios, seeds and metrics (docs/model.md §7). The layer above ``controllers`` and below
``training``: it builds controllers by name and takes every other policy as an object (or an
:class:`~evaluation.methods.Method` that builds it); it never imports ``training`` or torch.

- :mod:`~evaluation.episodes` starts, drives and records batches of episodes;
- :mod:`~evaluation.rollout` runs a policy over seeds (:class:`~evaluation.rollout.Rollout`);
- :mod:`~evaluation.metrics` the §7 metrics (pure numpy) and the reported columns;
- :mod:`~evaluation.methods` what an evaluation runs: controllers by name, policies;
- :mod:`~evaluation.compare` ``mas-envs compare`` (tables, figures, recorded runs);
- :mod:`~evaluation.sweep` ``mas-envs sweep`` (robustness maps), with
  :mod:`~evaluation.grid`, :mod:`~evaluation.chunks` and :mod:`~evaluation.ray_backend`;
- :mod:`~evaluation.benchmark` ``mas-envs benchmark`` on a frozen :mod:`~evaluation.suite`;
- :mod:`~evaluation.plots`, :mod:`~evaluation.simulate`, :mod:`~evaluation.stats`,
  :mod:`~evaluation.budget` (work bounds).
"""
