"""Any callable as a policy, on the same metrics: ``--policy module:function``."""

from __future__ import annotations

import json

import pytest

from controllers.callable import load_callable
from training.cli.main import main
from training.evaluation.rollout import rollout


def test_a_callable_runs_on_the_same_metrics_as_a_controller(tmp_path):
    out = tmp_path / "cmp"
    argv = ["compare", "--scenario", "paper-nominal", "--controllers", "zero", "--seeds", "2",
            "--policy", "tests.callable_policies:zero", "--policy",
            "tests.callable_policies:proportional", "--no-figures", "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    res = json.loads((out / "results.json").read_text())
    ctl = res["scenarios"]["paper-nominal"]["controllers"]
    assert ctl["tests.callable_policies:zero"] == ctl["zero"]  # identical runs, identical metrics
    assert res["decision_interval"]["tests.callable_policies:proportional"] == 5
    sse = ctl["tests.callable_policies:proportional"]["steady_state_error"]["mean"]
    assert sse < ctl["zero"]["steady_state_error"]["mean"]


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("wrong_shape", r"returned shape \(1,\) at step 0; expected \(E, N\) = \(1, 4\)"),
        ("nan_at_step_3", r"returned NaN/inf for follower_3 of env 1 at decision 3"),
        ("too_big", r"returned 1.5 \(outside \[-1, 1\]\) for follower_1 of env 0 at decision 0"),
    ],
)
def test_bad_callables_say_which_agent_and_step(name, match):
    pol = load_callable(f"tests.callable_policies:{name}")
    seeds = [0, 1] if name == "nan_at_step_3" else [0]
    with pytest.raises(ValueError, match=match):
        rollout(pol, "paper-nominal", seeds)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("tests.callable_policies", "not of the form"),
        ("tests.nowhere:f", "cannot import module"),
        ("tests.callable_policies:nothing", "has no 'nothing'"),
        ("numpy:pi", "is not callable"),
    ],
)
def test_bad_specs_are_clear(spec, match, capsys, tmp_path):
    with pytest.raises(ValueError, match=match):
        load_callable(spec)
    if ":" in spec:
        assert main(["compare", "--policy", spec, "--out", str(tmp_path / "c")]) == 2
        assert match in capsys.readouterr().err
