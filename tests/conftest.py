"""What several test modules share: the repository's paths, the paper presets' agents and
initial state, the example run, the sweep's axis paths. Helper functions are
:mod:`tests.helpers`. Slow tests carry ``@pytest.mark.slow`` and run with ``pytest -m slow``
(the default run deselects them: pyproject's ``addopts``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mas_envs

ROOT = Path(__file__).resolve().parents[1]
#: every preset (conformance suites run over all of them)
PRESETS = mas_envs.list_scenarios()
#: the agents of the 4-follower paper presets
AGENTS = [f"follower_{i}" for i in range(1, 5)]
#: the paper presets' initial state x(0) (follower x state)
PAPER_X0 = np.array([[0.8, 0.0], [-0.6, 0.0], [0.3, 0.0], [-1.0, 0.0]])
#: the trained run shipped with the repository (docs/experiments.md)
EXAMPLE_RUN = ROOT / "examples" / "runs" / "ppo-randomized-s0"
#: the swept fields of the sweep tests: a gain fault's amplitude, a sensor attack's
GAIN = "faults.gain[0].amplitude"
SENSOR = "attacks.sensor[0].amplitude"
