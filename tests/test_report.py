"""The experiment report's statistics against known answers (scipy's trimmed mean, a hand
bootstrap) and its grouping of runs by method."""

from __future__ import annotations

import numpy as np
import pytest

from training.evaluation.report import aggregate, iqm, score_matrices, stratified_bootstrap_ci


def test_iqm_is_the_25_percent_trimmed_mean():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    for n in (4, 8, 40, 50):
        x = rng.normal(size=n)
        assert iqm(x) == pytest.approx(stats.trim_mean(x, 0.25), rel=1e-12)
    assert iqm([1, 2, 3, 100]) == pytest.approx(2.5)
    assert iqm([0.1, 0.2, 0.3, np.inf]) == pytest.approx(0.25)  # one divergence in four: finite


def test_stratified_bootstrap_resamples_runs_within_each_task():
    # identical runs: no spread at all; the CI collapses onto the IQM
    s = np.tile(np.arange(10.0), (5, 1))
    assert stratified_bootstrap_ci(s) == pytest.approx((iqm(s), iqm(s)))
    # runs that differ: the CI covers the IQM and lies inside the range of the data
    rng = np.random.default_rng(1)
    s = rng.normal(1.0, 0.1, size=(5, 10)) + rng.normal(0, 0.2, size=(5, 1))
    lo, hi = stratified_bootstrap_ci(s, reps=500)
    assert s.min() < lo < iqm(s) < hi < s.max()
    # a single deterministic run: the CI comes from the evaluation seeds
    lo, hi = stratified_bootstrap_ci(s[:1], reps=500)
    assert lo < iqm(s[:1]) < hi


def test_runs_are_grouped_by_method():
    def entry(v):
        return {m: {"per_seed": v} for m in ("steady_state_error", "settling_time",
                                              "control_effort", "diverged")}  # fmt: skip

    results = {"scenarios": {"dos": {"controllers": {
        "pd": entry([0.2, 0.3]),
        "ppo:ppo-s0": entry([0.1, 0.1]),
        "ppo:ppo-s1": entry([0.1, "inf"]),
        "ppo:residual-ppo-s0": entry([0.05, 0.06]),
        "sac:x": {"skipped": "why"},
    }}}}  # fmt: skip
    m = score_matrices(results, "steady_state_error")["dos"]
    assert sorted(m) == ["pd", "ppo", "residual-ppo"]
    assert m["ppo"].shape == (2, 2) and np.isinf(m["ppo"][1, 1])
    table = aggregate(results)
    assert table["dos"]["ppo"]["runs"] == 2
    assert table["dos"]["residual-ppo"]["steady_state_error"]["iqm"] == pytest.approx(0.055)


def test_switch_metrics_from_a_compare_run(tmp_path):
    from training.evaluation.compare import compare
    from training.evaluation.report import switch_metrics

    compare(["direction-switch"], ["adaptive-fuzzy-nussbaum", "zero"], 2, tmp_path,
            figures=False, progress=False, overrides={"duration": 14.0}, log=lambda s: None)  # fmt: skip
    sw = switch_metrics(tmp_path)
    assert set(sw) == {"adaptive-fuzzy-nussbaum", "zero"}
    z = sw["zero"]
    assert z["peak_error"] > 1.0 and z["recovered"] == 0 and z["recovery_s"] == float("inf")
    n = sw["adaptive-fuzzy-nussbaum"]
    assert n["seeds"] == 2 and n["peak_error"] < z["peak_error"]
