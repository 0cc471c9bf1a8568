"""Evaluation: every policy — analytic controller, trained run or any callable — on the same
scenarios, seeds and metrics (docs/model.md §7).

- :mod:`~evaluation.rollout` runs a policy over seeds on the batched core;
- :mod:`~evaluation.metrics` the §7 metrics (pure numpy);
- :mod:`~evaluation.compare` ``mas-envs compare`` (tables, figures, recorded runs);
- :mod:`~evaluation.sweep` ``mas-envs sweep`` (robustness maps over fault × attack grids);
- :mod:`~evaluation.plots`, :mod:`~evaluation.simulate`,
  :mod:`~mas_envs.files` (files written atomically, interrupts lose nothing).

This is the one layer of ``mas_envs`` above ``controllers``: it builds controllers by name and
loads trained runs through :func:`training.load_policy` (lazily, so evaluating analytic
controllers never imports torch).
"""
