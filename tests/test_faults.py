"""Fault components (mas_envs/core/faults.py and the windows they share, core/windowed.py):
the range of a gain fault's value, a sinusoidal gain below its base, an unknown kind's hint,
and randomisation of a non-existent field — each a ``ScenarioError`` naming the field."""

from __future__ import annotations

import pytest

from mas_envs import ScenarioError, make_scenario


def test_gain_fault_value_must_be_positive():
    with pytest.raises(
        ScenarioError, match=r"faults\.gain\[0\].*loss value = 0\.0.*\(0\.0, 1\.0\]"
    ):
        make_scenario("paper-nominal", **{"faults.gain": [{"kind": "loss", "value": 0}]})
    with pytest.raises(ScenarioError, match=r"loss value = -0\.2"):
        make_scenario("paper-nominal", **{"faults.gain": [{"kind": "loss", "value": -0.2}]})
    with pytest.raises(ScenarioError, match=r"drift floor = 0\.0"):
        make_scenario("paper-nominal", **{"faults.gain": [{"kind": "drift", "floor": 0.0}]})


def test_sinusoidal_amplitude_must_be_below_base():
    with pytest.raises(ScenarioError, match=r"amplitude = 1\.0.*< base = 1\.0"):
        make_scenario(
            "paper-nominal",
            **{"faults.gain": [{"kind": "sinusoidal", "base": 1.0, "amplitude": 1.0}]},
        )
    with pytest.raises(ScenarioError, match=r"amplitude = -0\.9.*< base = 0\.5"):
        make_scenario(
            "paper-nominal",
            **{"faults.gain": [{"kind": "sinusoidal", "base": 0.5, "amplitude": -0.9}]},
        )
    # a randomisation range that crosses the limit is rejected too
    with pytest.raises(ScenarioError, match=r"amplitude"):
        make_scenario(
            "paper-nominal",
            **{"faults.gain": [{"kind": "sinusoidal", "randomize": {"amplitude": [0.0, 1.5]}}]},
        )


def test_unknown_fault_kind_with_hint():
    with pytest.raises(ScenarioError, match=r"kind = 'los' is unknown; did you mean 'loss'"):
        make_scenario("paper-nominal", **{"faults.gain": [{"kind": "los"}]})
    with pytest.raises(ScenarioError, match=r"needs a 'kind'"):
        make_scenario("paper-nominal", **{"faults.bias": [{"value": 0.5}]})
    with pytest.raises(ScenarioError, match=r"multiplicativ.*did you mean 'multiplicative'"):
        make_scenario("paper-nominal", **{"attacks.sensor": [{"kind": "multiplicativ"}]})


def test_randomize_non_existent_field():
    with pytest.raises(ScenarioError, match=r"randomize field 'valu'.*did you mean 'value'"):
        make_scenario(
            "paper-nominal",
            **{"faults.gain": [{"kind": "loss", "randomize": {"valu": [0.1, 0.5]}}]},
        )
    with pytest.raises(ScenarioError, match=r"randomize field 'agents'"):
        make_scenario(
            "paper-nominal",
            **{"faults.gain": [{"kind": "loss", "randomize": {"agents": [1, 2]}}]},
        )
    with pytest.raises(ScenarioError, match=r"randomize value = \(0\.8, 0\.2\).*low <= high"):
        make_scenario(
            "paper-nominal",
            **{"faults.gain": [{"kind": "loss", "randomize": {"value": [0.8, 0.2]}}]},
        )
