"""The benchmark suites: frozen, versioned lists of tasks (docs/benchmark.md).

A **task** is a set of episodes — scenarios × fixed evaluation seeds, random initial states —
judged by the success rule of docs/model.md §12 (no divergence, team settling time ≤ 5 s,
team steady-state error ≤ 0.15). Three kinds:

* ``scenario`` — one preset (the six evaluation scenarios);
* ``map`` — a coarse robustness map: a base scenario with two swept fields (the three maps of
  docs/robustness.md at 8 × 8 cells);
* ``held-out`` — a scenario drawn from a distribution disjoint from every training preset
  (``randomized``: ρ base ≥ 0.5, |bias| ≤ 0.7, deception ≤ 0.3, no control-channel injection,
  no DoS; ``randomized-direction`` adds d = ±1), so generalisation is part of the score.

A suite is frozen by its **hash**: the sha256 of every task's fully resolved scenarios (every
field, defaults included), seeds and thresholds. ``tests/test_benchmark.py`` pins each
version's hash, so a change to a preset, a default or the definition below fails the tests
unless it comes as a new version.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mas_envs import Scenario, make_scenario
from training.evaluation.grid import Axis, Grid


@dataclass(frozen=True)
class Task:
    """One task of a suite: ``base`` (a preset name) with ``overrides``; a ``map`` task also
    sweeps ``axes`` (``(path, lo, hi, n)``)."""

    name: str
    kind: str  # "scenario" | "map" | "held-out" | "distributed" | "adversarial"
    base: str
    seeds: tuple[int, ...]
    overrides: dict[str, Any] = field(default_factory=dict)
    axes: tuple[tuple[str, float, float, int], ...] = ()
    note: str = ""
    #: the integration the suite was frozen with (``integrator``, ``sim_dt``): a later change
    #: of the package's default does not change a frozen suite's episodes
    integration: dict[str, Any] = field(default_factory=dict)
    #: ``adversarial``: the attacker runs (paths from the repository root) and their budget
    pool: tuple[str, ...] = ()
    budget: str = ""

    def grid(self) -> Grid | _Single:
        """The task's cells (a map's grid, or one cell), random initial states."""
        if self.kind == "map":
            axes = [
                Axis(p, tuple(float(v) for v in np.linspace(lo, hi, n)))
                for p, lo, hi, n in self.axes
            ]
            return Grid(self.scenario(), axes, random_init=True)
        return _Single(self.scenario())

    def scenario(self) -> Scenario:
        return make_scenario(self.base).replace(
            **{"random_init": True, **self.integration, **self.overrides}
        )

    def n_episodes(self) -> int:
        """The episodes the task's score counts (an adversarial task: those of one attacker)."""
        return self.grid().n_cells * len(self.seeds)

    def resolved(self) -> dict[str, Any]:
        """Everything that decides the task's episodes, as plain data (what the hash covers;
        an adversarial task adds its budget and every attacker's name and model digest)."""
        g = self.grid()
        out = {
            "name": self.name,
            "kind": self.kind,
            "seeds": list(self.seeds),
            "cells": [g.scenario(c).to_dict() for c in range(g.n_cells)],
        }
        if self.kind == "adversarial":
            from training.evaluation.adversarial_track import pool_digest

            out |= {"budget": self.budget, "pool": list(self.pool),
                    "pool_sha256": pool_digest(self.pool)}  # fmt: skip
        return out


class _Single:
    """A one-cell grid (the interface :func:`training.evaluation.chunks.plan` reads)."""

    def __init__(self, scenario: Scenario):
        self._scenario = scenario
        self.n_cells = 1

    def scenario(self, cell: int) -> Scenario:
        return self._scenario


@dataclass(frozen=True)
class Suite:
    version: str
    tasks: tuple[Task, ...]
    thresholds: dict[str, float]

    def task(self, name: str) -> Task:
        for t in self.tasks:
            if t.name == name:
                return t
        raise KeyError(f"suite {self.version} has no task {name!r}")

    def resolved(self) -> dict[str, Any]:
        return {
            "version": self.version,
            "thresholds": self.thresholds,
            "tasks": [t.resolved() for t in self.tasks],
        }

    def hash(self) -> str:
        text = json.dumps(self.resolved(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()


# ---------------------------------------------------------------------------------- v1
#: evaluation seeds of v1, disjoint from the training envs' seeds (``seed + e``, small)
_SEEDS = tuple(range(10_000, 10_020))
_MAP_SEEDS = tuple(range(10_000, 10_005))
#: v1's integration, RK4 at h = 2.5 ms (docs/accuracy.md): its episodes keep it whatever the
#: package's default integration
_V1_INTEGRATION = {"integrator": "rk4", "sim_dt": 0.0025}


def _frozen_with(integration: dict[str, Any], tasks: tuple[Task, ...]) -> tuple[Task, ...]:
    return tuple(replace(t, integration=integration) for t in tasks)


V1 = Suite(
    version="v1",
    thresholds={"st_max": 5.0, "sse_max": 0.15, "delta": 0.1, "t_ss": 10.0},
    tasks=_frozen_with(_V1_INTEGRATION, (
        Task("paper-nominal", "scenario", "paper-nominal", _SEEDS),
        Task("paper-fault-attack", "scenario", "paper-fault-attack", _SEEDS),
        Task("severe-fault", "scenario", "severe-fault", _SEEDS),
        Task("dos", "scenario", "dos", _SEEDS),
        Task("reversed-direction", "scenario", "reversed-direction", _SEEDS),
        Task("direction-switch", "scenario", "direction-switch", _SEEDS),
        Task(
            "map-loss-deception", "map", "paper-fault-attack", _MAP_SEEDS,
            overrides={"name": "map-loss-deception", "faults.gain": [{"kind": "loss", "value": 1.0}]},
            axes=(("faults.gain[0].value", 0.05, 1.0, 8), ("attacks.sensor[0].amplitude", 0.0, 0.5, 8)),
            note="constant loss of effectiveness ρ x sensor deception amplitude (docs/robustness.md map 1)",
        ),
        Task(
            "map-bias-injection", "map", "paper-fault-attack", _MAP_SEEDS,
            overrides={"name": "map-bias-injection", "faults.bias": [{"kind": "constant", "value": 0.0}],
                       "attacks.sensor": [], "attacks.channel": [{"kind": "injection", "amplitude": 0.0}]},
            axes=(("faults.bias[0].value", 0.0, 10.0, 8), ("attacks.channel[0].amplitude", 0.0, 10.0, 8)),
            note="constant actuator bias x control-channel injection (map 2)",
        ),
        Task(
            "map-dos", "map", "paper-fault-attack", _MAP_SEEDS,
            overrides={"name": "map-dos", "attacks.sensor": [],
                       "attacks.dos": {"duty_cycle": 0.3, "mean_duration": 0.3}},
            axes=(("attacks.dos.duty_cycle", 0.05, 0.9, 8), ("attacks.dos.mean_duration", 0.01, 0.5, 8)),
            note="leader-link DoS: duty cycle x mean attack length (map 3)",
        ),
        Task(
            "heldout-deep-fault", "held-out", "paper-fault-attack", _SEEDS,
            overrides={"name": "heldout-deep-fault",
                       "faults.gain": [{"kind": "loss", "value": 0.2}],
                       "faults.bias": [{"kind": "constant", "value": 1.5}]},
            note="constant ρ = 0.2 and bias 1.5 on every follower from t = 0, with the paper's "
            "deception: deeper than any training preset (ρ ≥ 0.5, |ζ| ≤ 0.7)",
        ),
        Task(
            "heldout-injection-dos", "held-out", "paper-fault-attack", _SEEDS,
            overrides={"name": "heldout-injection-dos", "attacks.sensor": [],
                       "attacks.dos": {"duty_cycle": 0.2, "mean_duration": 0.1},
                       "attacks.channel": [{"kind": "injection", "amplitude": 2.0}]},
            note="the paper's faults, a leader-link DoS (duty 0.2, mean 0.1 s) and a "
            "control-channel injection of amplitude 2 together (no training preset has either)",
        ),
    )),
)  # fmt: skip

# ---------------------------------------------------------------------------------- v2
#: evaluation seeds of v2, disjoint from v1's and from every training env's
_V2_SEEDS = tuple(range(20_000, 20_020))
_V2_MAP_SEEDS = tuple(range(20_000, 20_005))
_V2_ADV_SEEDS = tuple(range(20_000, 20_008))
#: the defenders the committed attacker pool was trained against (examples/attacks/)
POOL_DEFENDERS = ("adaptive-fuzzy", "adaptive-fuzzy-nussbaum", "conventional", "pd", "smc-paper",
                  "direction-aware", "ppo-randomized-s0", "residual-ppo-s0", "robust",
                  "robust-dos-half", "robust-dos-half-memory", "sac-s0", "adversarial-defender",
                  "benchmarl-mappo", "adaptive-fuzzy-predictive")  # fmt: skip


def _pool(budget: str) -> tuple[str, ...]:
    return tuple(f"examples/attacks/{d}-{budget}/attacker" for d in POOL_DEFENDERS)


def _graph(n: int, **graph: Any) -> dict[str, Any]:
    """A graph-mode override of ``paper-fault-attack``: N followers, the local observation."""
    return {"n_agents": n, "graph": {"mode": "graph", "observation": "local", **graph}}


V2 = Suite(
    version="v2",
    thresholds=dict(V1.thresholds),
    tasks=_frozen_with(_V1_INTEGRATION, tuple(
        replace(t, seeds=_V2_MAP_SEEDS if t.kind == "map" else _V2_SEEDS) for t in V1.tasks
    ) + (
        Task(
            "adversarial-paper", "adversarial", "paper-fault-attack", _V2_ADV_SEEDS,
            pool=_pool("paper"), budget="paper",
            note="the paper's faults; a trained attacker on the sensor channel (Γ̄ = 0.1): the "
            "worst of the 15 committed attackers",
        ),
        Task(
            "adversarial-full", "adversarial", "paper-fault-attack", _V2_ADV_SEEDS,
            pool=_pool("full"), budget="full",
            note="the paper's faults; a trained attacker on the sensor, the control channel "
            "(Ω̄ = 2) and the leader link (jam duty ≤ 0.2): the worst of the 15 committed attackers",
        ),
        Task(
            "graph-regular3-16", "distributed", "paper-fault-attack", _V2_SEEDS,
            overrides={"name": "graph-regular3-16",
                       **_graph(16, topology="random-regular", degree=3, seed=11, pinned=2)},
            note="graph mode, 16 followers on a random 3-regular digraph (graph seed 11), 2 pinned",
        ),
        Task(
            "graph-er-64", "distributed", "paper-fault-attack", _V2_SEEDS,
            overrides={"name": "graph-er-64",
                       **_graph(64, topology="erdos-renyi", p=0.06, seed=12, pinned=4)},
            note="graph mode, 64 followers on an Erdős–Rényi digraph (p = 0.06, graph seed 12), "
            "4 pinned",
        ),
        Task(
            "graph-switching-16", "distributed", "paper-fault-attack", _V2_SEEDS,
            overrides={"name": "graph-switching-16",
                       **_graph(16, switching={"topology": "erdos-renyi", "p": 0.2, "tau": 2.0,
                                               "pinned": 2, "seed": 13})},
            note="graph mode, 16 followers; every 2 s a new Erdős–Rényi digraph (p = 0.2), 2 pinned",
        ),
    )),
)  # fmt: skip

SUITES: dict[str, Suite] = {"v1": V1, "v2": V2}


def get_suite(version: str | Suite) -> Suite:
    """A suite by version (``"v1"``), or a :class:`Suite` as it is (a custom one)."""
    if isinstance(version, Suite):
        return version
    if version not in SUITES:
        raise ValueError(f"unknown suite {version!r}; allowed: {', '.join(SUITES)}")
    return SUITES[version]
