"""What several test modules share: the repository's paths, the paper presets' agents and
initial state, the example run, the sweep's axis paths, the VecEnv tests' batch, the decision
interval tests' hold, the fuzz tests' hypothesis settings, the training tests' quick settings
and their one trained run (a session fixture). Helper functions are :mod:`tests.helpers`. Slow
tests carry ``@pytest.mark.slow`` and run with ``pytest -m slow`` (the default run deselects
them: pyproject's ``addopts``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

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

#: the VecEnv tests' batch: E envs of N followers, observation size D (global mode, m = 2)
E, N, D = 2, 4, 8
SLOTS = E * N

#: the decision interval of the held views' tests; it does not divide the 25 control steps of
#: DECISION_SHORT, so the last hold is cut by the time limit
DECISION_K = 7
DECISION_SHORT = {"duration": 0.25}  # 25 control steps

#: hypothesis settings of the fuzz tests (random scenarios, random bad actions)
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: the scenario the training tests train on
SCENARIO = "paper-fault-attack"
#: quick settings: 16 slots × 32 steps = 512 steps per PPO rollout, 2 evaluations, 2 checkpoints
QUICK = {
    "n_steps": 32,
    "batch_size": 256,
    "n_epochs": 2,
    "eval_freq": 1500,
    "eval_seeds": 2,
    "checkpoint_freq": 1500,
}


@pytest.fixture(scope="module")
def one_torch_thread():
    """Small MLPs on a shared 2-core machine: one intra-op thread is ~10x faster than two
    (oversubscription); the results are the same. A module takes it with
    ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    torch = pytest.importorskip("torch")
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def run(tmp_path_factory) -> Path:
    """One quick PPO run through the CLI, shared by the tests that only read it (trained once
    per test run, on one torch thread)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from tests.helpers import train_argv, write_config
    from training.cli.main import main

    tmp = tmp_path_factory.mktemp("train")
    cfg = write_config(tmp / "quick.yaml", **QUICK)
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        assert main(train_argv(tmp / "run", cfg)) == 0
    finally:
        torch.set_num_threads(n)
    return tmp / "run"
