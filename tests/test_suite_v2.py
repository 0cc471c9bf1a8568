"""Suite v2 (training/evaluation/suite.py, adversarial_track.py): its tracks, the worst-over-pool
rule of the adversarial tasks, and the scores a benchmark gives them (docs/benchmark.md)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from training.attack import attack_tools
from training.evaluation.adversarial_track import worst, worst_attacker
from training.evaluation.benchmark import benchmark
from training.evaluation.graded import episode_scores
from training.evaluation.suite import POOL_DEFENDERS, V1, V2, Suite, Task

POOL = ("examples/attacks/adaptive-fuzzy-paper/attacker", "examples/attacks/pd-full/attacker")


def test_v2_keeps_v1s_tasks_on_new_seeds_and_adds_the_two_tracks():
    v1 = {t.name: t for t in V1.tasks}
    kinds = {}
    for t in V2.tasks:
        kinds.setdefault(t.kind, []).append(t.name)
        if t.name in v1:  # the same episodes' definition, other seeds
            assert t.base == v1[t.name].base and t.overrides == v1[t.name].overrides
            assert not set(t.seeds) & set(v1[t.name].seeds)
    assert kinds["adversarial"] == ["adversarial-paper", "adversarial-full"]
    assert len(kinds["distributed"]) == 3
    for name in kinds["adversarial"]:
        t = V2.task(name)
        assert len(t.pool) == len(POOL_DEFENDERS) == 15 and t.budget == name.split("-")[1]
    sizes = sorted(V2.task(n).scenario().n_agents for n in kinds["distributed"])
    assert sizes == [16, 16, 64]
    assert V2.task("graph-switching-16").scenario().graph.time_varying


def test_the_worst_attacker_is_the_one_with_the_lowest_mean():
    task = SimpleNamespace(pool=("a", "b", "c"), seeds=(1, 2))
    values = np.array([0.9, 0.7, 0.2, 0.6, 0.5, 0.5])  # means 0.8, 0.4, 0.5
    np.testing.assert_array_equal(worst(task, values), [0.2, 0.6])
    assert worst_attacker(task, values) == "b"


@pytest.mark.slow
def test_an_adversarial_task_scores_the_worst_attacker_graded_by_hand(tmp_path):
    """Two attackers, two seeds: the graded task score is the smaller of the two attackers'
    mean episode scores, computed here from the stored episodes and floors."""
    adv = Task("adv", "adversarial", "paper-fault-attack", (7, 8), pool=POOL, budget="full",
               integration={"integrator": "rk4", "sim_dt": 0.0025})  # fmt: skip
    suite = Suite("test", (adv,), dict(V1.thresholds))
    benchmark(["adaptive-fuzzy", "zero"], suite=suite, out_dir=tmp_path, progress=False,
              figures=False, graded=True, attack_tools=attack_tools())  # fmt: skip
    rows = np.load(tmp_path / "episodes" / "adaptive-fuzzy" / "adv.npy")
    assert rows.shape[0] == len(POOL) * 2
    g = json.loads((tmp_path / "graded.json").read_text())
    by_attacker = episode_scores(rows, g["floors"]["adv"]).reshape(len(POOL), 2).mean(axis=1)
    score = g["methods"]["adaptive-fuzzy"]["tasks"]["adv"]["score"]
    assert score == pytest.approx(by_attacker.min(), abs=1e-12)
    assert by_attacker.max() - by_attacker.min() > 0.05  # the two attackers differ
    card = json.loads((tmp_path / "scorecard.json").read_text())
    entry = card["methods"]["adaptive-fuzzy"]["tasks"]["adv"]
    assert entry["worst_attacker"] in POOL and entry["n_episodes"] == 2
    assert g["methods"]["zero"]["tasks"]["adv"]["score"] == 0.0


def test_a_suite_with_adversarial_tasks_needs_the_attack_tools(tmp_path):
    with pytest.raises(ValueError, match="pass attack_tools"):
        benchmark(["zero"], suite="v2", out_dir=tmp_path, graded=True, progress=False)


def test_exploit_needs_the_graded_v2_suite(tmp_path):
    with pytest.raises(ValueError, match="--exploit needs --graded"):
        benchmark(["zero"], suite="v2", out_dir=tmp_path / "a", exploit=True, progress=False)
    with pytest.raises(ValueError, match="adversarial-full"):
        benchmark(["zero"], suite="v1", out_dir=tmp_path / "b", exploit=True, graded=True,
                  progress=False)  # fmt: skip


@pytest.mark.slow
def test_exploit_reports_a_fresh_attackers_score_beside_the_suite_score(tmp_path):
    """--exploit: a (tiny) fresh attacker per method, its graded score in graded.json beside the
    method's score, which it does not change."""
    from training.attack import attack
    from training.evaluation.adversarial_track import AttackTools
    from training.policy import load_policy

    def tiny(defender, budget, out, **kw):
        return attack(defender, budget, out, **(kw | {"timesteps": 4096}), n_eval=2)

    adv = Task("adversarial-full", "adversarial", "paper-fault-attack", (7,), pool=POOL[1:],
               budget="full", integration={"integrator": "rk4", "sim_dt": 0.0025})  # fmt: skip
    suite = Suite("test", (adv,), dict(V1.thresholds))
    kw = dict(suite=suite, progress=False, figures=False, graded=True)
    benchmark(["pd", "zero"], out_dir=tmp_path / "a", attack_tools=AttackTools(load_policy), **kw)
    benchmark(["pd", "zero"], out_dir=tmp_path / "b", exploit=True,
              attack_tools=AttackTools(load_policy, tiny), **kw)  # fmt: skip
    plain = json.loads((tmp_path / "a" / "graded.json").read_text())["methods"]
    g = json.loads((tmp_path / "b" / "graded.json").read_text())["methods"]
    assert g["pd"]["score"] == plain["pd"]["score"]  # beside the score, not in it
    x = g["pd"]["exploit"]
    assert x["budget"] == "full" and x["episodes"] == 2 and 0.0 <= x["score"] <= 1.0
    assert (tmp_path / "b" / "exploit" / "pd" / "attack.json").is_file()
    assert "exploit" not in g["zero"]
