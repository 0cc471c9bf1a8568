"""The committed graph-general run (docs/experiments.md, "Graphs at scale"): one shared PPO
policy on the ``local`` observation, trained on random graphs of 8 followers, loads and runs on
graphs of other sizes it never saw, and there beats the paper's law."""

from __future__ import annotations

import numpy as np
import pytest

import mas_envs
from tests.conftest import ROOT
from training.evaluation.metrics import steady_state_error
from training.evaluation.rollout import rollout
from training.policy import load_policy

RUN = ROOT / "examples" / "runs" / "graph-general"


def _graph(n, topology="ring", **kw):
    graph = {"mode": "graph", "topology": topology, "observation": "local"} | kw
    return mas_envs.make_scenario("paper-fault-attack", n_agents=n, random_init=True, graph=graph)


def _team_sse(policy, sc, seeds=(0, 1)):
    run = rollout(policy, sc, list(seeds), record_estimates=False)
    return steady_state_error(run.t, run.error).max(axis=-1), run.diverged_step


def test_trained_on_eight_followers():
    pol = load_policy(RUN)
    assert pol.scenario.n_agents == 8 and pol.scenario.graph.observation == "local"


def test_it_runs_on_a_ring_of_16_and_beats_the_papers_law_there():
    """Ring of 16, the paper's faults and deception: no divergence, and team SSE at most 0.7×
    adaptive-fuzzy's on the same episodes (measured 0.70 against 1.47, median of seeds 0-7)."""
    sc = _graph(16)
    learned, div = _team_sse(load_policy(RUN), sc)
    law, _ = _team_sse("adaptive-fuzzy", sc)
    assert np.all(np.isfinite(learned)) and np.all(div < 0)
    assert np.all(learned <= 0.7 * law), (learned, law)


@pytest.mark.parametrize(
    "n, topology, kw", [(64, "ring", {}), (48, "erdos-renyi", {"p": 0.06, "seed": 1})]
)
def test_it_stays_bounded_on_larger_graphs(n, topology, kw):
    """Measured (median of 8 seeds): ring of 64 0.85, Erdős–Rényi of 64 0.41; adaptive-fuzzy
    diverges on the ring of 64 (8 of 8 seeds)."""
    learned, div = _team_sse(load_policy(RUN), _graph(n, topology, **kw))
    assert np.all(div < 0) and np.all(learned < 1.2), learned


def test_a_dense_layout_scenario_is_refused_in_one_line():
    dense = mas_envs.make_scenario("paper-fault-attack", n_agents=8, random_init=True,
                                   graph={"mode": "graph", "topology": "ring"})  # fmt: skip
    with pytest.raises(ValueError, match="was trained on observations") as e:
        rollout(load_policy(RUN), dense, [0])
    assert "\n" not in str(e.value)
