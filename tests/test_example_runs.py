"""The committed runs of ``examples/runs`` (docs/robustness.md, docs/experiments.md): each
loads through the safe loader, was trained with the configuration its docs name, and still
tracks on ``paper-fault-attack`` (the paper's initial states) better than the paper's own law
does there (``adaptive-fuzzy``: SSE 0.088) — measured 0.058 (PPO), 0.054 (residual), 0.066
(robust), 0.055 (robust-dos-half), 0.081 (robust-dos-half-memory), 0.080 (SAC with its
defaults, the sliding term). The direction-aware run
is checked on what it is for: a reversed and a switching control direction."""

from __future__ import annotations

import json

import pytest

from mas_envs import make_scenario
from tests.conftest import ROOT
from training.config import TrainConfig
from training.evaluation.rollout import rollout
from training.policy import load_policy

RUNS = ROOT / "examples" / "runs"
#: runs for an unknown control direction: not held to the paper-scenario bounds below
DIRECTION_RUNS = {"direction-aware"}

#: run -> (training config file it came from, or None for the defaults; training scenario)
TRAINED_WITH = {
    "ppo-randomized-s0": (None, "randomized"),
    "sac-s0": (None, "randomized"),
    "residual-ppo-s0": ("residual_ppo.yaml", "randomized"),
    "robust": ("robust_residual_ppo.yaml", "examples/scenarios/robust-randomized-mild.yaml"),
    "robust-dos-half": (
        "robust_dos_half_residual_ppo.yaml",
        "examples/scenarios/randomized-dos-half.yaml",
    ),
    "robust-dos-half-memory": (
        "robust_dos_half_memory_residual_ppo.yaml",
        "examples/scenarios/randomized-dos-half.yaml",
    ),
    "direction-aware": ("direction_aware_residual_ppo.yaml", "randomized-direction"),
    "adversarial-defender": ("adversarial_defender.yaml", "randomized"),
    "graph-general": ("graph_general.yaml", "examples/scenarios/graph-general.yaml"),
}
#: runs on graph mode's local observation (docs/model.md §5.3): they cannot run on the global
#: paper scenario; tests/test_graph_general.py checks them on graphs of 16 to 64 followers
GRAPH_RUNS = {"graph-general"}
#: runs trained against attackers (docs/adversary.md): measured not to track better than the
#: paper's law without attack (SSE 0.094, settling 7.9 s on the paper's initial states)
ADVERSARIAL_RUNS = {"adversarial-defender"}


#: settling time bound on the paper's initial states where a run does not settle faster than
#: adaptive-fuzzy (2.30 s there): robust-dos-half settles with its base law (2.37 s measured);
#: what it adds is a smaller steady error (0.055 vs 0.089) and the robustness maps
SETTLES_BY = {"robust-dos-half": 2.45}
#: steady-state error bound on the paper's initial states (default 0.08): robust-dos-half-memory
#: is measured at 0.081, still below adaptive-fuzzy's 0.088; what it adds is the robustness maps
SSE_BY = {"robust-dos-half-memory": 0.085, "sac-s0": 0.085}  # SAC (sliding term): 0.080


#: runs exported by examples/benchmarl_mappo.py (an actor's weights and meta.json, no
#: TrainConfig; their defaults are checked in tests/test_batched_clients.py)
ACTOR_RUNS = {"benchmarl-mappo"}


def test_every_committed_run_is_listed():
    assert {p.name for p in RUNS.iterdir() if p.is_dir()} == set(TRAINED_WITH) | ACTOR_RUNS


def test_the_benchmarl_mappo_run_tracks_on_the_fault_attack_scenario():
    """BenchMARL's MAPPO, trained on ``randomized`` in at most 20 minutes (meta.json's wall_s),
    tracks on ``paper-fault-attack`` from random initial states: SSE <= 0.15 and no divergence
    (docs/experiments.md, "BenchMARL MAPPO")."""
    meta = json.loads((RUNS / "benchmarl-mappo" / "meta.json").read_text())
    assert meta["algorithm"] == "mappo" and meta["scenario"] == "randomized"
    assert meta["seed"] == 0 and meta["wall_s"] <= 1200
    sc = make_scenario("paper-fault-attack", random_init=True)
    m = rollout(load_policy(RUNS / "benchmarl-mappo"), sc, [0, 1]).metrics()
    assert not m["diverged"].any() and float(m["steady_state_error"].max()) <= 0.15


@pytest.mark.parametrize("name", sorted(TRAINED_WITH))
def test_committed_run_matches_its_documented_configuration(name):
    cfg = TrainConfig.from_run(RUNS / name / "config.yaml")
    source, scenario = TRAINED_WITH[name]
    assert cfg.scenario == scenario and cfg.seed == 0
    if source is not None:
        documented = TrainConfig.from_yaml(ROOT / "examples" / source)
        fields = ("algo", "residual", "residual_scale", "residual_gate", "decision_interval",
                  "frame_stack", "timesteps", "n_epochs", "time_budget_s")  # fmt: skip
        for field in fields:
            assert getattr(cfg, field) == getattr(documented, field), field
    meta = json.loads((RUNS / name / "meta.json").read_text())
    assert meta["complete"]
    if meta["stopped_by"] != "time budget":
        assert meta["num_timesteps"] >= cfg.timesteps


@pytest.mark.parametrize(
    "name", sorted(set(TRAINED_WITH) - DIRECTION_RUNS - ADVERSARIAL_RUNS - GRAPH_RUNS)
)
def test_committed_run_tracks_better_than_the_paper_law(name):
    run = rollout(load_policy(RUNS / name), make_scenario("paper-fault-attack"), [0])
    m = run.metrics()
    assert not m["diverged"].any()
    assert float(m["steady_state_error"].max()) <= SSE_BY.get(name, 0.08)  # adaptive-fuzzy: 0.088
    assert float(m["settling_time"].max()) <= SETTLES_BY.get(name, 1.75)


def test_the_adversarial_defender_tracks_without_attack():
    """No divergence and SSE <= 0.07 on paper-fault-attack (measured 0.057; adaptive-fuzzy
    0.089)."""
    m = rollout(load_policy(RUNS / "adversarial-defender"), make_scenario("paper-fault-attack"),
                [0]).metrics()  # fmt: skip
    assert not m["diverged"].any() and float(m["steady_state_error"].max()) <= 0.07


def test_the_adversarial_defender_withstands_the_strongest_scripted_full_attack():
    """Under the scripted attack that is strongest against adaptive-fuzzy in the full budget
    (sensor and injection at 0.5 Hz, the leader's link jammed for the last 4 s), 4 evaluation
    seeds: adaptive-fuzzy's median SSE is about 0.40, the adversarial defender's below half of
    it (its base law tracks a predicted leader while the link is jammed)."""
    import numpy as np

    from mas_envs.adversary import make_budget
    from training.evaluation.attack_runs import run_attack
    from training.scripted_attacks import scripted_attacks

    b = make_budget("full")
    wave = scripted_attacks(b, 20.0)["sensor+injection:sin@0.5+jam-late"]
    seeds = [10_000, 10_001, 10_002, 10_003]
    sse = {}
    for d in ("adaptive-fuzzy", str(RUNS / "adversarial-defender")):
        m = run_attack(wave, d, b, "paper-fault-attack", seeds, 10, random_init=True)
        assert not m["diverged"].any()
        sse[d] = float(np.median(m["steady_state_error"]))
    assert sse["adaptive-fuzzy"] > 0.3
    assert sse[str(RUNS / "adversarial-defender")] < 0.5 * sse["adaptive-fuzzy"]


def test_the_direction_aware_run_tracks_a_reversed_and_a_switched_direction():
    """On the paper's initial states, with its LSTM state carried through the episode: a
    reversed direction tracked (SSE measured 0.079 at most; the target is 0.15) and a switch
    at 10 s recovered from faster and with a smaller peak than the Nussbaum law alone
    (measured: peak 0.58, last outside the 0.1 band at 11.39 s, |e| <= 0.051 after 12 s;
    adaptive-fuzzy-nussbaum 0.87 and 11.61 s)."""
    import numpy as np

    pol = load_policy(RUNS / "direction-aware")
    assert pol.config.residual_gate == (0.25, 0.45)
    rev = rollout(pol, make_scenario("reversed-direction"), [0]).metrics()
    assert not rev["diverged"].any() and float(rev["steady_state_error"].max()) <= 0.15

    def after_switch(run):  # peak |e| after the switch, last time outside the 0.1 band
        err = np.abs(run.error[0])
        after = run.t > 10.0
        outside = run.t[after][err[:, after].max(axis=0) > 0.1]
        return err[:, after].max(), (outside.max() if outside.size else 10.0), err

    sw = rollout(pol, make_scenario("direction-switch"), [0])
    law = rollout("adaptive-fuzzy-nussbaum", make_scenario("direction-switch"), [0])
    assert not sw.diverged.any() and not law.diverged.any()
    peak, last_out, err = after_switch(sw)
    law_peak, law_last_out, _ = after_switch(law)
    assert peak <= 0.75 < law_peak  # measured 0.58 against the law's 0.87
    assert last_out <= 11.5 < law_last_out  # measured 11.39 s against the law's 11.61 s
    assert err[:, sw.t > 12.0].max() <= 0.1
