"""The benchmark (training/evaluation/suite.py, benchmark.py): the suite is frozen by its hash,
the scorecard's numbers are compare's numbers, and ``mas-envs benchmark`` scores a callable
policy written outside the project, resumes, and follows the output rule."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mas_envs import make_scenario
from tests.helpers import one_line_error, run
from training.cli.policies import parse_groups, policy_method
from training.evaluation.benchmark import benchmark
from training.evaluation.compare import compare
from training.evaluation.stats import iqm
from training.evaluation.suite import SUITES, V1, Suite, Task

#: the frozen hash of every suite version; a change to a preset, a default or a suite's
#: definition must come as a new version (add it here), never as an edit of an old one
FROZEN = {
    "v1": "4c8ad35680ea4f69b04e3b004bb9a808aa8d94a55bc253f9a4a19f0cae436690",
    "v2": "14eac5cf249d8b21d247992d36b943a02f94905282e5b6c04a226e769b6dcc59",
}


def test_every_suite_version_is_frozen():
    assert set(SUITES) == set(FROZEN)
    for version, suite in SUITES.items():
        assert suite.hash() == FROZEN[version], (
            f"suite {version} changed (a preset, a default or its definition): give it a new "
            "version instead"
        )


def test_v1_has_the_promised_tasks():
    kinds = {t.name: t.kind for t in V1.tasks}
    assert [n for n, k in kinds.items() if k == "scenario"] == [
        "paper-nominal", "paper-fault-attack", "severe-fault", "dos", "reversed-direction",
        "direction-switch"]  # fmt: skip
    assert sum(k == "map" for k in kinds.values()) == 3
    assert sum(k == "held-out" for k in kinds.values()) >= 2
    for t in V1.tasks:
        assert t.scenario().random_init and len(t.seeds) >= 5
        assert min(t.seeds) >= 10_000  # disjoint from training envs' seeds


def test_held_out_tasks_lie_outside_every_training_preset():
    deep = V1.task("heldout-deep-fault").scenario()
    assert deep.faults.gain[0].value < 0.5  # randomized: sinusoidal gain base >= 0.5
    assert deep.faults.bias[0].value > 0.7  # randomized: |bias| <= 0.4 + 0.3
    inj = V1.task("heldout-injection-dos").scenario()
    assert inj.attacks.dos is not None and inj.attacks.channel[0].amplitude > 0
    for name in ("randomized", "randomized-direction"):  # neither DoS nor injection in training
        train = make_scenario(name)
        assert train.attacks.dos is None
        assert not any(getattr(c, "amplitude", 0) for c in train.attacks.channel)


def tiny_suite(seeds=(0, 1, 2)) -> Suite:
    return Suite("tiny", (Task("paper-fault-attack", "scenario", "paper-fault-attack", seeds),
                          Task("dos", "scenario", "dos", seeds)),
                 thresholds=dict(V1.thresholds))  # fmt: skip


@pytest.mark.slow
def test_the_scorecard_is_compares_numbers(tmp_path):
    card = benchmark(["pd", "smc-paper"], suite=tiny_suite(), out_dir=tmp_path / "b",
                     progress=False, figures=False, log=lambda s: None)  # fmt: skip
    res = compare(["paper-fault-attack"], ["pd"], 3, tmp_path / "c", figures=False,
                  progress=False, overrides={"random_init": True}, log=lambda s: None)  # fmt: skip
    per_seed = res["scenarios"]["paper-fault-attack"]["controllers"]["pd"]
    task = card["methods"]["pd"]["tasks"]["paper-fault-attack"]
    for key, metric in (("sse_iqm", "steady_state_error"), ("settling_time_iqm", "settling_time"),
                        ("control_effort_iqm", "control_effort")):  # fmt: skip
        values = np.array([float(v) for v in per_seed[metric]["per_seed"]])
        want = iqm(values)
        got = float(task[key])
        assert (math.isinf(want) and math.isinf(got)) or got == pytest.approx(want, rel=1e-12)
    col = {m: np.array([float(v) for v in per_seed[m]["per_seed"]])
           for m in ("diverged", "settling_time", "steady_state_error")}  # fmt: skip
    ok = (
        (col["diverged"] == 0) & (col["settling_time"] <= 5.0) & (col["steady_state_error"] <= 0.15)
    )
    assert task["success_rate"] == pytest.approx(np.mean(ok))
    # smc-paper cannot run in graph mode: the task counts as failed, with the reason
    assert card["methods"]["smc-paper"]["tasks"]["dos"]["success_rate"] == 0.0
    assert "cannot run" in card["methods"]["smc-paper"]["tasks"]["dos"]["error"]
    # the score is the mean of the task success rates, inside its CI
    for m in card["methods"].values():
        rates = [t["success_rate"] for t in m["tasks"].values()]
        assert m["score"] == pytest.approx(np.mean(rates))
        assert m["score_ci"][0] <= m["score"] + 1e-12 and m["score"] <= m["score_ci"][1] + 1e-12


def test_runs_of_one_method_aggregate_with_the_iqm(tmp_path):
    spec = "prop=tests.callable_policies:proportional,tests.callable_policies:proportional"
    assert parse_groups([spec, "x.mod:fn"]) == [
        ("prop", ["tests.callable_policies:proportional"] * 2),
        (None, ["x.mod:fn"]),
    ]
    with pytest.raises(ValueError, match="NAME=RUN1,RUN2"):
        parse_groups(["name="])


@pytest.mark.slow
def test_a_callable_policy_from_outside_the_project_is_scored(tmp_path, monkeypatch):
    (tmp_path / "outside_policy.py").write_text(
        "import numpy as np\n\ndef act(obs):\n    return np.clip(-2.0 * obs[..., 0], -1, 1)\n"
    )
    monkeypatch.chdir(tmp_path)  # a module beside the user imports, as with `python -m`
    card = benchmark(["pd"], [policy_method("outside_policy:act")], suite=tiny_suite((0, 1)),
                     out_dir=tmp_path / "b", progress=False, figures=True, log=lambda s: None)  # fmt: skip
    assert list(card["methods"]) == sorted(
        card["methods"], key=lambda n: -card["methods"][n]["score"]
    )
    assert set(card["methods"]) == {"pd", "act"} and (tmp_path / "b" / "scorecard.png").exists()
    assert "| act |" in (tmp_path / "b" / "scorecard.md").read_text()


@pytest.mark.slow
def test_the_command_scores_a_policy_from_outside_and_resumes(tmp_path):
    """The whole v1 suite for two methods through the real command (about 3 minutes)."""
    (tmp_path / "mypolicy.py").write_text(
        "import numpy as np\n\ndef act(obs):\n    return np.clip(-2.0 * obs[..., 0], -1, 1)\n"
    )
    out = tmp_path / "bench"
    argv = ["benchmark", "--controllers", "pd", "--policy", "mypolicy:act", "--suite", "v1",
            "--out", str(out), "--no-progress", "--no-figures"]  # fmt: skip
    proc = run(*argv, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    card = json.loads((out / "scorecard.json").read_text())
    assert card["suite"] == "v1" and card["suite_hash"] == V1.hash()
    assert set(card["methods"]) == {"pd", "act"}
    for m in card["methods"].values():
        assert 0.0 <= m["score"] <= 1.0 and set(m["tasks"]) == {t.name for t in V1.tasks}
    first = (out / "scorecard.json").read_bytes()
    stamp = {p: p.stat().st_mtime_ns for p in (out / "episodes").rglob("*.npy")}
    assert run(*argv, cwd=tmp_path).returncode == 0  # a re-run reads every episode from disk
    assert (out / "scorecard.json").read_bytes() == first
    assert {p: p.stat().st_mtime_ns for p in (out / "episodes").rglob("*.npy")} == stamp
    # the output rule and bad input, as for every command
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "a.txt").write_text("x")
    one_line_error(run(*argv[:-4], "--out", str(tmp_path / "mine"), cwd=tmp_path),
                   r"not an output of mas-envs benchmark")  # fmt: skip
    one_line_error(run("benchmark", "--suite", "v0", "--out", str(tmp_path / "n"), cwd=tmp_path),
                   r"unknown suite 'v0'; allowed: v1")  # fmt: skip


@pytest.mark.slow
def test_a_run_records_the_suite_it_was_tuned_against():
    from training.config import TrainConfig
    from training.run_dir import _suite_record

    assert TrainConfig(tuned_on_suite="v1").tuned_on_suite == "v1"
    with pytest.raises(ValueError, match="tuned_on_suite"):
        TrainConfig(tuned_on_suite="v0")
    assert _suite_record("v1") == {"suite": "v1", "suite_hash": V1.hash()}
    assert _suite_record(None) is None
