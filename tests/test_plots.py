"""training.evaluation.plots: every paper figure is written as a valid, non-blank PNG; gaps are skipped."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.image import imread

import mas_envs
from training.evaluation.plots import paper_figures
from training.evaluation.rollout import rollout

CONTROLLERS = ("adaptive-fuzzy", "smc-paper", "zero")
SCENARIOS = ("paper-nominal", "paper-fault-attack")

EXPECTED = [
    "fig03_membership.png",
    "fig04_tracking_paper-nominal.png",
    "fig04_tracking_paper-fault-attack.png",
    "fig05_input_nominal.png",
    "fig06_input_fault_attack.png",
    "fig07_gain_fault.png",
    "fig08_bias_fault.png",
    "fig09_deception.png",
    "fig10_fuzzy_f1.png",
    "fig11_fuzzy_f2.png",
    "fig12_surface_nominal.png",
    "fig13_surface_fault_attack.png",
    "fig14_x1_nominal.png",
    "fig15_x1_fault_attack.png",
    "fig16_x2_nominal.png",
    "fig17_x2_fault_attack.png",
    "table2_metrics.png",
]


@pytest.fixture(scope="module")
def runs():
    # 11 s so the fault-attack run enters the 10–18 s deception window
    out = {}
    for s in SCENARIOS:
        sc = mas_envs.make_scenario(s, duration=11.0, control_dt=0.02)
        out[s] = {c: rollout(c, sc, seeds=[0, 1]) for c in CONTROLLERS}
    return out


def _check_png(path):
    img = imread(path)
    assert img.ndim == 3 and img.shape[2] in (3, 4), img.shape
    assert img.shape[0] > 100 and img.shape[1] > 100
    flat = img[..., :3].reshape(-1, 3)
    assert np.ptp(flat, axis=0).max() > 0.1, f"{path.name} is a single colour"


@pytest.mark.slow
def test_all_paper_figures(runs, tmp_path):
    written = paper_figures(runs, tmp_path)
    names = sorted(p.name for p in written)
    assert names == sorted(EXPECTED)
    for name in EXPECTED:
        path = tmp_path / name
        assert path.is_file()
        _check_png(path)


@pytest.mark.slow
def test_missing_controllers_and_scenarios_are_skipped(runs, tmp_path):
    partial = {"paper-fault-attack": {"zero": runs["paper-fault-attack"]["zero"]}, "dos": {}}
    written = paper_figures(partial, tmp_path)
    names = {p.name for p in written}
    # zero has no estimates: no fuzzy / surface figures, but the rest falls back to it
    assert "fig10_fuzzy_f1.png" not in names and "fig13_surface_fault_attack.png" not in names
    assert {"fig03_membership.png", "fig06_input_fault_attack.png", "fig09_deception.png"} <= names
    assert not any("nominal" in n for n in names)
    for p in written:
        _check_png(p)
    assert [p.name for p in paper_figures({}, tmp_path / "empty")] == ["fig03_membership.png"]


@pytest.mark.slow
def test_diverged_seed_does_not_crash(runs, tmp_path):
    # a tiny divergence bound makes the uncontrolled run diverge and leave NaN behind
    sc = mas_envs.make_scenario("paper-fault-attack", duration=2.0, x_limit=1.05)
    zero = rollout("zero", sc, seeds=[0])
    assert zero.diverged[0] and np.isnan(zero.state).any()
    # and an adaptive-fuzzy run whose seed 0 is NaN from mid-episode on, estimates included
    afz = dataclasses.replace(runs["paper-fault-attack"]["adaptive-fuzzy"])
    half = afz.t.size // 2
    afz.state = afz.state.copy()
    afz.state[0, ..., half:] = np.nan
    afz.error = afz.state[:, :, 0] - afz.y_r
    afz.estimates = {k: v.copy() for k, v in afz.estimates.items()}
    for v in afz.estimates.values():
        v[0, ..., half:] = np.nan
    written = paper_figures({"paper-fault-attack": {"adaptive-fuzzy": afz, "zero": zero}}, tmp_path)
    assert {"fig10_fuzzy_f1.png", "fig13_surface_fault_attack.png", "table2_metrics.png"} <= {
        p.name for p in written
    }
    for p in written:
        _check_png(p)
