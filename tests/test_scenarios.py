"""Scenario presets, (de)serialisation, overrides and validation messages (docs/model.md §8)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import mas_envs
from mas_envs import Scenario, ScenarioError, make_scenario
from mas_envs.core.faults import LossOfEffectiveness, SinusoidalBias, SinusoidalGain
from tests.conftest import PRESETS, ROOT


# --------------------------------------------------------------------------- presets
def test_random_direction_draws_signs_and_switch_times_per_episode():
    core = mas_envs.BatchedCore(make_scenario("randomized-direction"), 200)
    core.reset(seeds=0)
    rows = core.chgain[:, :, 0]  # (E, N, [before, after, when, end])
    before, after, when = rows[..., 0], rows[..., 1], rows[..., 2]
    assert set(np.unique(before)) == {-1.0, 1.0} and set(np.unique(after)) == {-1.0, 1.0}
    assert 0.4 < (before < 0).mean() < 0.6 and 0.4 < (before != after).mean() < 0.6
    assert when.min() >= 5.0 and when.max() <= 15.0
    first = rows.copy()
    core.reset(seeds=0)
    np.testing.assert_array_equal(core.chgain[:, :, 0], first)  # seeded
    core.reset(seeds=1)
    assert not np.array_equal(core.chgain[:, :, 0], first)


def test_list_scenarios_names_the_model_presets_in_order():
    assert PRESETS == [
        "paper-nominal",
        "paper-fault-attack",
        "severe-fault",
        "reversed-direction",
        "direction-switch",
        "dos",
        "randomized",
        "randomized-direction",
    ]


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_builds_and_is_consistent(name):
    sc = make_scenario(name)
    assert isinstance(sc, Scenario)
    assert sc.name == name
    assert sc.description
    assert sc.n_agents == 4 and sc.order == 2
    assert sc.control_dt == 0.01 and sc.sim_dt == 0.0025 and sc.duration == 20.0
    assert sc.substeps == 4 and sc.max_steps == 2000
    assert sc.agents == [f"follower_{i}" for i in range(1, 5)]
    # a core can be built from it (graph, faults, attacks compile)
    core = mas_envs.BatchedCore(sc, 2)
    obs = core.reset(seeds=0)
    assert obs.shape == (2, 4, core.obs_dim)
    assert np.all(np.isfinite(obs))


def test_preset_contents_match_model():
    pfa = make_scenario("paper-fault-attack")
    (gain,) = pfa.faults.gain
    (bias,) = pfa.faults.bias
    assert isinstance(gain, SinusoidalGain)
    assert (gain.base, gain.amplitude, gain.state_coef, gain.freq) == (1.0, 0.3, 1.0, 1.0)
    assert gain.freq_scales_with_agent
    assert isinstance(bias, SinusoidalBias)
    assert (bias.amplitude, bias.freq, bias.offset) == (0.15, 1.5, 0.0)
    (dec,) = pfa.attacks.sensor
    assert (dec.amplitude, dec.w1, dec.w2, dec.onset, dec.end) == (0.1, 1.0, 2.0, 10.0, 18.0)
    assert pfa.initial_state.values == ((0.8, 0.0), (-0.6, 0.0), (0.3, 0.0), (-1.0, 0.0))

    nominal = make_scenario("paper-nominal")
    assert nominal.faults.gain == () and nominal.faults.bias == ()
    assert nominal.attacks.sensor == () and nominal.attacks.channel == ()
    assert nominal.attacks.dos is None

    severe = make_scenario("severe-fault")
    (loss,) = severe.faults.gain
    assert isinstance(loss, LossOfEffectiveness)
    assert (loss.value, loss.onset, loss.agents) == (0.4, 5.0, (1, 3))
    assert severe.faults.bias[0].value == 0.5 and severe.faults.bias[0].onset == 8.0
    assert severe.attacks.sensor[0].amplitude == 0.3

    assert make_scenario("reversed-direction").attacks.channel[0].gain == -1.0
    sw = make_scenario("direction-switch").attacks.channel[0]
    assert (sw.onset, sw.before, sw.after) == (10.0, 1.0, -1.0)
    dos = make_scenario("dos")
    assert dos.graph.mode == "graph" and dos.attacks.dos.duty_cycle == 0.3
    assert make_scenario("randomized").random_init is True


def test_unknown_preset_has_hint():
    with pytest.raises(ScenarioError, match=r"papr-nominal.*did you mean 'paper-nominal'"):
        make_scenario("papr-nominal")


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("name", PRESETS)
def test_dict_round_trip(name):
    sc = make_scenario(name)
    data = sc.to_dict()
    assert isinstance(data, dict)
    back = Scenario.from_dict(data)
    assert back == sc
    assert back.to_dict() == data


@pytest.mark.parametrize("name", PRESETS)
def test_yaml_round_trip_text_and_file(name, tmp_path):
    sc = make_scenario(name)
    text = sc.to_yaml()
    assert isinstance(text, str) and "control_dt" in text
    assert Scenario.from_yaml(text) == sc

    path = tmp_path / f"{name}.yaml"
    written = sc.to_yaml(path)
    assert path.read_text() == written
    assert Scenario.from_yaml(path) == sc
    assert Scenario.from_yaml(str(path)) == sc
    # a YAML file is also accepted by make_scenario, with overrides on top
    assert make_scenario(str(path)) == sc
    assert make_scenario(str(path), duration=5.0).duration == 5.0


def test_round_trip_keeps_infinite_end_and_randomize_ranges():
    sc = make_scenario("randomized")
    back = Scenario.from_yaml(sc.to_yaml())
    assert math.isinf(back.faults.gain[0].end)
    assert back.faults.gain[0].randomize == {"base": (0.5, 1.2), "amplitude": (0.0, 0.4)}
    assert back == sc


def test_round_trip_of_a_modified_scenario():
    sc = make_scenario(
        "paper-nominal",
        n_agents=3,
        random_init=True,
        **{
            "faults.gain": [{"kind": "drift", "rate": -0.05, "agents": [2]}],
            "graph.mode": "graph",
            "graph.pinning": [1.0, 0.0, 0.5],
        },
    )
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert Scenario.from_yaml(sc.to_yaml()) == sc


# --------------------------------------------------------------------------- overrides
def test_top_level_override():
    sc = make_scenario("paper-fault-attack", duration=5.0, u_max=10.0, integrator="euler")
    assert (sc.duration, sc.u_max, sc.integrator) == (5.0, 10.0, "euler")
    assert sc.max_steps == 500
    # everything else unchanged
    base = make_scenario("paper-fault-attack")
    assert sc.faults == base.faults and sc.attacks == base.attacks


def test_dotted_and_double_underscore_overrides():
    sc = make_scenario("paper-nominal", **{"reference.freq": 1.0})
    assert sc.reference.freq == 1.0
    assert sc.reference.amplitude == 0.5  # merged, not replaced
    sc2 = make_scenario("paper-nominal", reference__freq=1.0)
    assert sc2 == sc
    sc3 = make_scenario("paper-nominal", reference={"freq": 1.0})
    assert sc3 == sc
    # the reference actually changes: y_r(t) = 0.5 cos(1.0 t)
    t = np.array([1.3])
    assert sc.reference.derivatives(t, 2)[0, 0] == pytest.approx(0.5 * math.cos(1.3), abs=1e-14)


def test_list_override_replaces_faults():
    sc = make_scenario(
        "paper-fault-attack", **{"faults.gain": [{"kind": "loss", "value": 0.5, "onset": 2.0}]}
    )
    (g,) = sc.faults.gain
    assert isinstance(g, LossOfEffectiveness) and g.value == 0.5 and g.onset == 2.0
    assert len(sc.faults.bias) == 1  # untouched sibling


def test_replace_method_validates():
    sc = make_scenario("paper-nominal")
    assert sc.replace(duration=2.0).duration == 2.0
    assert sc.duration == 20.0  # frozen original unchanged
    with pytest.raises(ScenarioError, match="duration"):
        sc.replace(duration=-1.0)


# --------------------------------------------------------------------------- validation
def test_unknown_top_level_key_did_you_mean():
    with pytest.raises(ScenarioError, match=r"contrl_dt.*did you mean 'control_dt'"):
        make_scenario("paper-nominal", contrl_dt=0.1)
    with pytest.raises(ScenarioError, match=r"contrl_dt.*did you mean 'control_dt'"):
        Scenario.from_dict({"contrl_dt": 0.1})


def test_unknown_nested_key_did_you_mean():
    with pytest.raises(ScenarioError, match=r"'frq'.*did you mean 'freq'"):
        make_scenario("paper-nominal", **{"reference.frq": 1.0})
    with pytest.raises(ScenarioError, match=r"'refrence'.*did you mean 'reference'"):
        make_scenario("paper-nominal", **{"refrence.freq": 1.0})
    with pytest.raises(ScenarioError, match=r"'valu'.*did you mean 'value'"):
        Scenario.from_dict({"faults": {"gain": [{"kind": "loss", "valu": 0.5}]}})


@pytest.mark.parametrize(
    "field,value",
    [
        ("control_dt", -0.01),
        ("control_dt", 0.0),
        ("sim_dt", 0.0),
        ("sim_dt", -0.001),
        ("duration", 0.0),
        ("u_max", -1.0),
        ("x_limit", 0.0),
    ],
)
def test_nonpositive_values_rejected_with_field_and_value(field, value):
    with pytest.raises(ScenarioError, match=rf"{field} = {re.escape(repr(value))}.*out of range"):
        make_scenario("paper-nominal", **{field: value})


def test_non_finite_time_step_rejected():
    with pytest.raises(ScenarioError, match=r"control_dt = nan.*finite"):
        make_scenario("paper-nominal", control_dt=float("nan"))


def test_sim_dt_must_divide_control_dt():
    with pytest.raises(ScenarioError, match=r"sim_dt = 0\.003 does not divide control_dt = 0\.01"):
        make_scenario("paper-nominal", sim_dt=0.003)
    with pytest.raises(ScenarioError, match=r"sim_dt = 0\.02 does not divide control_dt"):
        make_scenario("paper-nominal", sim_dt=0.02)
    with pytest.raises(ScenarioError, match=r"control_dt = 0\.03 does not divide duration = 20"):
        make_scenario("paper-nominal", control_dt=0.03)
    # the paper's own setting is allowed (both steps set: the default sim_dt is 2.5 ms) ...
    sc = make_scenario("paper-nominal", control_dt=0.001, sim_dt=0.001)
    assert sc.substeps == 1 and sc.max_steps == 20000
    # ... and control_dt alone below the default sim_dt says what to set
    with pytest.raises(
        ScenarioError, match=r"sim_dt = 0\.0025 does not divide control_dt = 0\.001.*sim_dt set too"
    ):
        make_scenario("paper-nominal", control_dt=0.001)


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


def test_graph_without_spanning_tree_names_unreachable_followers():
    # follower 1 pinned, receives from nobody; 3 and 4 only listen to each other; 2 listens to 1
    adj = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]]
    with pytest.raises(ScenarioError, match=r"spanning tree.*follower_3, follower_4") as exc:
        make_scenario("paper-nominal", **{"graph.adjacency": adj})
    assert "follower_2" not in str(exc.value) and "follower_1" not in str(exc.value)
    # no pinned follower at all: everyone unreachable
    with pytest.raises(ScenarioError, match=r"follower_1, follower_2, follower_3, follower_4"):
        make_scenario("paper-nominal", **{"graph.pinning": [0, 0, 0, 0]})
    # the same graph with follower 3 pinned is fine
    sc = make_scenario("paper-nominal", **{"graph.adjacency": adj, "graph.pinning": [1, 0, 1, 0]})
    assert sc.graph.matrices(4)[1].tolist() == [1, 0, 1, 0]


def test_mismatched_agent_counts():
    with pytest.raises(ScenarioError, match=r"initial_state\.values has 4 rows but n_agents = 3"):
        make_scenario("paper-nominal", n_agents=3)
    # with random_init the paper rows are not used
    assert make_scenario("paper-nominal", n_agents=3, random_init=True).n_agents == 3
    with pytest.raises(ScenarioError, match=r"adjacency has shape \(2, 2\).*\(4, 4\)"):
        make_scenario("paper-nominal", **{"graph.adjacency": [[0, 1], [1, 0]]})
    with pytest.raises(ScenarioError, match=r"pinning has 3 entries.*4"):
        make_scenario("paper-nominal", **{"graph.pinning": [1, 0, 0]})
    with pytest.raises(ScenarioError, match=r"agents contains 7.*1\.\.4"):
        make_scenario("paper-nominal", **{"faults.gain": [{"kind": "loss", "agents": [7]}]})
    with pytest.raises(ScenarioError, match=r"initial_state\.values\[1\] has 3 entries"):
        make_scenario(
            "paper-nominal",
            **{"initial_state.values": [[0.1, 0.0], [0.2, 0.0, 0.0], [0.3, 0.0], [0.4, 0.0]]},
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


def test_other_choice_errors():
    with pytest.raises(ScenarioError, match=r"integrator = 'rk5'.*did you mean 'rk4'"):
        make_scenario("paper-nominal", integrator="rk5")
    with pytest.raises(ScenarioError, match=r"graph mode = 'globl'"):
        make_scenario("paper-nominal", **{"graph.mode": "globl"})
    with pytest.raises(ValueError, match=r"reference kind = 'cos'"):
        make_scenario("paper-nominal", **{"reference.kind": "cos"})
    with pytest.raises(ScenarioError, match=r"end = 3\.0 must be greater than onset = 5\.0"):
        make_scenario(
            "paper-nominal", **{"faults.gain": [{"kind": "loss", "onset": 5.0, "end": 3.0}]}
        )


@pytest.mark.parametrize(
    "override,pattern",
    [
        ({"control_dt": "fast"}, r"control_dt must be a number, got 'fast'"),
        ({"n_agents": 2.5}, r"n_agents must be an integer, got 2\.5"),
        ({"n_agents": True}, r"n_agents must be an integer"),
        ({"random_init": "yes"}, r"random_init must be true or false, got 'yes'"),
        ({"reference.freq": "x"}, r"reference\.freq must be a number, got 'x'"),
        ({"integrator": 4}, r"integrator must be a string"),
        ({"faults.gain": {"kind": "loss"}}, r"faults\.gain must be a list"),
        ({"faults.gain": ["loss"]}, r"faults\.gain\[0\] must be a mapping with a 'kind'"),
    ],
)
def test_wrong_types_raise_type_error(override, pattern):
    with pytest.raises(TypeError, match=pattern):
        make_scenario("paper-nominal", **override)


def test_from_dict_of_non_mapping_and_bad_yaml():
    with pytest.raises(TypeError):
        Scenario.from_dict(["control_dt", 0.1])  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="mapping"):
        Scenario.from_yaml("- 1\n- 2\n")


def test_the_term_table_is_what_the_docs_list():
    """docs/model.md §1 lists every plant-term kind of TERM_KINDS with its code and formula."""

    from mas_envs.core.plant import TERM_KINDS

    doc = (ROOT / "docs" / "model.md").read_text()
    for kind, (code, formula, _) in TERM_KINDS.items():
        assert f"| `{kind}` | {code} | `{formula}` |" in doc, kind


# --------------------------------------------------------------------------- list-element overrides
def test_overrides_reach_list_elements():
    sc = make_scenario("severe-fault", **{"faults.gain[0].value": 0.2,
                                          "attacks.sensor[0].amplitude": 0.05,
                                          "faults.bias[-1].value": 0.1})  # fmt: skip
    assert sc.faults.gain[0].value == 0.2 and sc.attacks.sensor[0].amplitude == 0.05
    assert sc.faults.bias[0].value == 0.1
    assert sc.faults.gain[0].agents == (1, 3)  # the rest of the element is kept
    assert make_scenario("dos", **{"attacks.dos.duty_cycle": 0.5}).attacks.dos.duty_cycle == 0.5
    # the simulation sees it: a stronger loss of effectiveness after t = 5 s
    core = mas_envs.BatchedCore(sc, 1)
    assert core.gain[0, 0, 0, 0] == 0.2


@pytest.mark.parametrize(
    ("path", "match"),
    [
        ("faults.gain[3].value", r"faults\.gain\[3\] is out of range: faults\.gain has 1 element"),
        ("faults.gian[0].value", r"unknown faults field 'gian'; did you mean 'gain'"),
        ("faults.gain[0].valu", r"unknown faults\.gain\[0\] field 'valu'; did you mean 'value'"),
        ("x_limit[0]", r"scenario\.x_limit is not a list"),
        ("faults.gain[0].value", r"loss value"),  # a value out of its range: the field's own error
    ],
)
def test_bad_list_overrides_name_what_is_wrong(path, match):
    value = -1.0 if match == "loss value" else 0.3
    with pytest.raises(ScenarioError, match=match):
        make_scenario("severe-fault", **{path: value})


def test_yaml_base_with_overrides(tmp_path):
    f = tmp_path / "cell.yaml"
    f.write_text("base: severe-fault\noverrides:\n  faults.gain[0].value: 0.25\n"
                 "  attacks.sensor[0].amplitude: 0.1\n")  # fmt: skip
    sc = make_scenario(str(f))
    assert sc.faults.gain[0].value == 0.25 and sc.name == "severe-fault"
    f.write_text("base: severe-fault\nextra: 1\n")
    with pytest.raises(ScenarioError, match="takes only 'base' and 'overrides'"):
        make_scenario(str(f))


def test_cli_set_overrides(tmp_path, capsys):
    import json

    from cli.main import main

    out = tmp_path / "c"
    argv = ["compare", "--scenario", "severe-fault", "--controllers", "zero", "--seeds", "1",
            "--set", "faults.gain[0].value=0.2", "--set", "duration=12", "--no-figures",
            "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    from evaluation.rollout import Rollout

    run = Rollout.load(out / "runs" / "severe-fault__zero.npz")
    assert run.scenario["faults"]["gain"][0]["value"] == 0.2 and run.t[-1] == 12.0
    assert json.loads((out / "results.json").read_text())["seeds"] == [0]
    assert main([*argv[:-1], str(tmp_path / "d"), "--set", "faults.gain[2].value=1"]) == 2
    assert "faults.gain has 1 element" in capsys.readouterr().err
    assert main(["compare", "--set", "novalue", "--out", str(tmp_path / "e")]) == 2
    assert "not of the form PATH=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize("duty, mean", [(0.9, 0.01), (0.3, 0.3), (0.05, 0.01), (0.5, 0.05)])
def test_dos_lookup_by_bisection_equals_the_scan(duty, mean):
    """The O(log K) lookup of drawn (sorted, disjoint) DoS intervals gives the scan's answer at
    random times and exactly at interval starts and ends (half-open windows)."""
    from mas_envs.core.dos import DoSAttack, dos_blocked, intervals_ordered

    rng = np.random.default_rng(7)
    iv = DoSAttack(duty_cycle=duty, mean_duration=mean).draw_intervals(32, 2, 20.0, rng)
    assert intervals_ordered(iv)
    times = [rng.uniform(0, 21, 32) for _ in range(200)]
    for j in range(0, iv.shape[2], max(1, iv.shape[2] // 20)):
        for side in (0, 1):
            t = iv[:, 0, j, side].copy()
            times.append(np.where(np.isfinite(t), t, 1.0))
    for t in times:
        np.testing.assert_array_equal(dos_blocked(iv, t, True), dos_blocked(iv, t, False))
    overlapping = np.array([[[[0.0, 2.0], [1.0, 3.0]]]])
    assert not intervals_ordered(overlapping)
