"""The graded score (training/evaluation/graded.py) and the probability of improvement
(training/evaluation/stats.py): the score is the formula of docs/benchmark.md on hand-made
metrics, monotone in the steady-state error and the settling time, 0 on divergence and at the
zero-control floor; the probability of improvement is 1/2 between identical methods and 1 for
a method above another on every episode; ``mas-envs benchmark --graded`` writes its own files
and leaves the scorecard as it is without the flag."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from training.evaluation.benchmark import benchmark
from training.evaluation.graded import REFERENCE, episode_scores, ramp, task_floor
from training.evaluation.metrics import COLUMNS
from training.evaluation.stats import probability_of_improvement
from training.evaluation.suite import V1, Suite, Task

SSE_REF, ST_REF = REFERENCE["steady_state_error"], REFERENCE["settling_time"]
#: a task's floor for the hand-made episodes
FLOOR = {"steady_state_error": 2.0, "settling_time": 20.0}


def rows(sse, st, diverged=0.0) -> np.ndarray:
    """Benchmark rows (one per episode, :data:`COLUMNS`) with the given team SSE, settling
    time and divergence flag; every other metric is irrelevant to the graded score (NaN)."""
    sse, st, div = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, float))
                                         for v in (sse, st, diverged)))  # fmt: skip
    out = np.full((len(sse), len(COLUMNS)), np.nan)
    out[:, COLUMNS.index("steady_state_error")] = sse
    out[:, COLUMNS.index("settling_time")] = st
    out[:, COLUMNS.index("diverged")] = div
    return out


def g(sse, st, diverged=0.0, floor=FLOOR) -> np.ndarray:
    return episode_scores(rows(sse, st, diverged), floor)


def test_the_reference_level_scores_1_and_the_floor_0():
    assert g(SSE_REF, ST_REF)[0] == 1.0
    assert g(0.0, 0.0)[0] == 1.0  # better than the reference: still 1
    assert g(FLOOR["steady_state_error"], FLOOR["settling_time"])[0] == 0.0
    assert g(50.0, math.inf)[0] == 0.0  # worse than the floor, never settled


def test_a_midpoint_is_the_formula_by_hand():
    sse = math.sqrt(SSE_REF * FLOOR["steady_state_error"])  # halfway in log: its ramp is 1/2
    st = 5.0  # log(20 / 5) / log(20 / 1)
    by_hand = (0.5 + math.log(20.0 / 5.0) / math.log(20.0 / 1.0)) / 2
    assert g(sse, st)[0] == pytest.approx(by_hand, rel=1e-12)
    # one metric at its reference, the other never settled: half the credit
    assert g(SSE_REF, math.inf)[0] == 0.5
    assert g(0.2, 1.0)[0] == pytest.approx((math.log(2.0 / 0.2) / math.log(2.0 / 0.05) + 1) / 2)


def test_the_score_is_monotone_and_continuous_in_both_metrics():
    rng = np.random.default_rng(0)
    sse = np.exp(rng.uniform(np.log(0.01), np.log(10.0), (2, 2000)))
    st = np.exp(rng.uniform(np.log(0.1), np.log(40.0), (2, 2000)))
    st[:, :100] = np.inf
    a, b = g(sse[0], st[0]), g(sse[1], st[1])
    better = (sse[0] <= sse[1]) & (st[0] <= st[1])
    assert np.all(a[better] >= b[better]) and better.sum() > 400
    assert np.all((a >= 0) & (a <= 1))
    # one metric at a time, the other held: non-increasing, strictly between reference and floor
    grid = np.linspace(0.0, 3.0, 3001)
    for k, fixed in ((0, 3.0), (1, 0.3)):
        x = grid * (1 if k == 0 else 10.0)
        s = g(x, fixed) if k == 0 else g(fixed, x)
        assert np.all(np.diff(s) <= 0)
        ref, floor = (SSE_REF, 2.0) if k == 0 else (ST_REF, 20.0)
        inside = (x > ref) & (x < floor)
        assert np.all(np.diff(s)[inside[:-1] & inside[1:]] < 0)
        assert np.max(np.abs(np.diff(s))) < 0.01  # no jump on a fine grid
    # ramps meet their end values continuously
    for ref, floor in ((SSE_REF, 2.0), (ST_REF, 20.0)):
        assert ramp(ref * (1 + 1e-9), ref, floor) == pytest.approx(1.0, abs=1e-8)
        assert ramp(floor * (1 - 1e-9), ref, floor) == pytest.approx(0.0, abs=1e-8)


def test_a_diverged_episode_scores_0():
    assert g(0.0, 0.0, diverged=1.0)[0] == 0.0
    assert g(np.inf, np.inf, diverged=1.0)[0] == 0.0
    assert list(g([0.05, 0.05], [1.0, 1.0], diverged=[0.0, 1.0])) == [1.0, 0.0]


def test_the_floor_is_the_zero_controllers_best_episode_and_zero_scores_0():
    zero = rows([2.8, 2.1, np.inf, 3.0], [np.inf, np.inf, np.inf, np.inf], [0, 0, 1, 0])
    floor = task_floor(zero, horizon=20.0)
    assert floor == {"steady_state_error": 2.1, "settling_time": 20.0}  # settling capped at T
    assert np.all(episode_scores(zero, floor) == 0.0)
    assert task_floor(rows([2.0], [12.0]), 20.0)["settling_time"] == 12.0
    with pytest.raises(ValueError, match="no room for a graded score"):
        task_floor(rows([0.01], [np.inf]), 20.0, "easy")
    with pytest.raises(ValueError, match="diverges in every episode of hard"):
        task_floor(rows([np.inf], [np.inf], [1.0]), 20.0, "hard")
    with pytest.raises(ValueError, match="0 < reference < floor"):
        ramp(1.0, 2.0, 1.0)


def test_the_probability_of_improvement():
    rng = np.random.default_rng(1)
    x = [rng.uniform(size=20), rng.uniform(size=8)]
    p, lo, hi = probability_of_improvement(x, x)
    assert p == 0.5 and lo < 0.5 < hi  # identical methods
    better = [a + 1.0 for a in x]  # above every score of the other method, on every task
    assert probability_of_improvement(better, x) == (1.0, 1.0, 1.0)
    assert probability_of_improvement(x, better) == (0.0, 0.0, 0.0)
    # by hand: task 1, pairs (0.1: 0, 0), (0.6: 1, 1/2), (0.9: 1, 1) -> 3.5 / 6; task 2: 1/2 (a tie)
    p, lo, hi = probability_of_improvement([[0.1, 0.6, 0.9], [0.3]], [[0.5, 0.6], [0.3]])
    assert p == pytest.approx((3.5 / 6 + 0.5) / 2) and lo <= p <= hi
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement(x, x[:1])


def tiny_suite() -> Suite:
    seeds = (0, 1, 2)
    return Suite("tiny", (Task("paper-fault-attack", "scenario", "paper-fault-attack", seeds),
                          Task("dos", "scenario", "dos", seeds)),
                 thresholds=dict(V1.thresholds))  # fmt: skip


def _files(folder) -> set[str]:
    return {p.name for p in folder.iterdir()}


@pytest.mark.slow
def test_graded_writes_its_own_files_and_leaves_the_scorecard(tmp_path):
    quiet = dict(suite=tiny_suite(), progress=False, figures=True, log=lambda s: None)
    plain = tmp_path / "plain"
    card = benchmark(["adaptive-fuzzy", "smc-paper"], out_dir=plain, **quiet)
    # the default output is the set of files it always was
    assert _files(plain) == {".mas-envs-output.json", "episodes", "scorecard.json",
                             "scorecard.md", "scorecard.png"}  # fmt: skip
    graded = tmp_path / "graded"
    assert benchmark(["adaptive-fuzzy", "smc-paper"], out_dir=graded, graded=True, **quiet) == card
    assert _files(graded) == _files(plain) | {"graded.json", "graded.md", "floor"}
    for name in ("scorecard.json", "scorecard.md"):
        assert (graded / name).read_bytes() == (plain / name).read_bytes()
    gcard = json.loads((graded / "graded.json").read_text())
    assert gcard["suite"] == "tiny" and gcard["reference"] == REFERENCE
    # every task's score is the mean of the formula over its episodes, against zero's floor
    zero = {t.name: np.load(graded / "floor" / f"{t.name}.npy") for t in tiny_suite().tasks}
    af = gcard["methods"]["adaptive-fuzzy"]
    for t in tiny_suite().tasks:
        floor = task_floor(zero[t.name], 20.0)
        assert gcard["floors"][t.name] == floor
        mine = np.load(graded / "episodes" / "adaptive-fuzzy" / f"{t.name}.npy")
        assert af["tasks"][t.name]["score"] == pytest.approx(episode_scores(mine, floor).mean())
    assert af["score"] == pytest.approx(np.mean([v["score"] for v in af["tasks"].values()]))
    assert af["score_ci"][0] <= af["score"] <= af["score_ci"][1]
    # smc-paper cannot run in graph mode (dos): 0 there, with the reason
    assert gcard["methods"]["smc-paper"]["tasks"]["dos"]["score"] == 0.0
    assert "cannot run" in gcard["methods"]["smc-paper"]["tasks"]["dos"]["error"]
    first, second = list(gcard["methods"])
    poi = gcard["methods"][first]["improvement_over_next"]
    assert poi["method"] == second and 0.5 <= poi["probability"] <= 1.0
    assert "improvement_over_next" not in gcard["methods"][second]
    assert "| adaptive-fuzzy |" in (graded / "graded.md").read_text()
    # with zero among the methods its episodes are the floor's, and it scores 0
    both = tmp_path / "with-zero"
    benchmark(["zero", "adaptive-fuzzy"], out_dir=both, graded=True, **quiet)
    assert "floor" not in _files(both)
    zcard = json.loads((both / "graded.json").read_text())
    assert zcard["floors"] == gcard["floors"] and zcard["methods"]["zero"]["score"] == 0.0


def test_the_command_line_flag():
    from training.cli.main import build_parser

    parser = build_parser()
    assert parser.parse_args(["benchmark", "--graded"]).graded is True
    assert parser.parse_args(["benchmark"]).graded is False  # the default: the scorecard alone
