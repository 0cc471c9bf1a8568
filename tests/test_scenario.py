"""The scenario (mas_envs/scenario.py): (de)serialisation, overrides (dotted, list elements,
``--set``) and validation messages (docs/model.md §8); and, property-based (hypothesis), every
valid random scenario simulates with finite observations until the divergence flag, every
invalid one raises the config error (``ScenarioError``), never a crash from inside numpy or
numba."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import mas_envs
from mas_envs import Scenario, ScenarioError, make_scenario, parallel_env
from mas_envs.core.faults import LossOfEffectiveness
from tests.conftest import FUZZ, PRESETS


# ---------------------------------------------------------------------------------- round trips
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


# ------------------------------------------------------------------------------------ overrides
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


# ----------------------------------------------------------------------------------- validation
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
    # the paper's own setting is allowed (both steps set: the default sim_dt is 10 ms) ...
    sc = make_scenario("paper-nominal", control_dt=0.001, sim_dt=0.001, integrator="rk4")
    assert sc.substeps == 1 and sc.max_steps == 20000
    # ... and control_dt alone below the default sim_dt says what to set
    with pytest.raises(
        ScenarioError, match=r"sim_dt = 0\.01 does not divide control_dt = 0\.001.*sim_dt set too"
    ):
        make_scenario("paper-nominal", control_dt=0.001)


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


def test_other_choice_errors():
    with pytest.raises(ScenarioError, match=r"integrator = 'rk-4'.*did you mean 'rk4'"):
        make_scenario("paper-nominal", integrator="rk-4")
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


# ----------------------------------------------------------------------- list-element overrides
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


def test_cli_set_overrides(tmp_path, capsys):
    import json

    from training.cli.main import main

    out = tmp_path / "c"
    argv = ["compare", "--scenario", "severe-fault", "--controllers", "zero", "--seeds", "1",
            "--set", "faults.gain[0].value=0.2", "--set", "duration=12", "--no-figures",
            "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    from training.evaluation.rollout import Rollout

    run = Rollout.load(out / "runs" / "severe-fault__zero.npz")
    assert run.scenario["faults"]["gain"][0]["value"] == 0.2 and run.t[-1] == 12.0
    assert json.loads((out / "results.json").read_text())["seeds"] == [0]
    assert main([*argv[:-1], str(tmp_path / "d"), "--set", "faults.gain[2].value=1"]) == 2
    assert "faults.gain has 1 element" in capsys.readouterr().err
    assert main(["compare", "--set", "novalue", "--out", str(tmp_path / "e")]) == 2
    assert "not of the form PATH=VALUE" in capsys.readouterr().err


# ----------------------------------------------------------------------------- random scenarios
finite = st.floats(-1e3, 1e3, allow_nan=False)


@st.composite
def scenario_data(draw) -> dict:
    """A valid scenario as the plain mapping a YAML file would hold."""
    n = draw(st.integers(1, 5))
    dt = draw(st.sampled_from([0.005, 0.01, 0.02]))
    sub = draw(st.sampled_from([1, 2, 5]))
    agents = st.lists(st.integers(1, n), max_size=n, unique=True)
    window = {"onset": draw(st.floats(0.0, 0.3)), "agents": draw(agents)}
    gain = draw(st.sampled_from([
        [],
        [{"kind": "loss", "value": draw(st.floats(0.05, 1.0)), **window}],
        [{"kind": "sinusoidal", "amplitude": draw(st.floats(0.0, 0.5))}],
        [{"kind": "stuck", "agents": [1]}],
    ]))  # fmt: skip
    bias = draw(st.sampled_from([[], [{"kind": "constant", "value": draw(st.floats(-2, 2))}]]))
    sensor = draw(st.sampled_from([
        [], [{"kind": "multiplicative", "amplitude": draw(st.floats(0.0, 0.5))}],
        [{"kind": "additive", "amplitude": draw(st.floats(0.0, 0.5))}],
    ]))  # fmt: skip
    gain_d = draw(st.floats(0.2, 2.0)) * draw(st.sampled_from([-1.0, 1.0]))
    channel = draw(st.sampled_from([[], [{"kind": "gain", "gain": gain_d}],
                                    [{"kind": "injection", "amplitude": draw(st.floats(0, 2))}]]))  # fmt: skip
    mode = "global" if n == 1 else draw(st.sampled_from(["global", "graph"]))
    data = {
        "n_agents": n,
        "control_dt": dt,
        "sim_dt": dt / sub,
        "duration": dt * draw(st.integers(5, 40)),
        "integrator": draw(st.sampled_from(["rk6", "rk4", "euler"])),
        "u_max": draw(st.floats(1.0, 100.0)),
        "random_init": True,
        "graph": {"mode": mode},
        "faults": {"gain": gain, "bias": bias},
        "attacks": {"sensor": sensor, "channel": channel,
                    "dos": draw(st.sampled_from([None, {"duty_cycle": draw(st.floats(0.05, 0.6)),
                                                        "mean_duration": 0.05}]))},
        "reward": {"error_cap": draw(st.floats(0.1, 10.0)), "team_weight": draw(st.floats(0, 1))},
    }  # fmt: skip
    return data


@FUZZ
@given(data=scenario_data(), seed=st.integers(0, 2**31 - 1), k=st.integers(1, 4))
def test_every_valid_scenario_gives_finite_observations(data, seed, k):
    sc = mas_envs.Scenario.from_dict(data)
    env = parallel_env(sc, decision_interval=k)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    while env.agents:
        for o in obs.values():
            assert np.all(np.isfinite(o))
        act = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(act)
        assert all(math.isfinite(r) for r in rew.values())
    for o in obs.values():  # the last observation too, diverged or not
        assert np.all(np.isfinite(o))


BAD_VALUES = [
    ("n_agents", 0), ("n_agents", 2.5), ("n_agents", "four"), ("control_dt", -0.01),
    ("control_dt", float("nan")), ("sim_dt", 0.003), ("duration", 0.015), ("u_max", 0.0),
    ("u_max", [50]), ("x_limit", float("inf")), ("integrator", "rk45"), ("random_init", "yes"),
    ("colour", "red"), ("graph", {"mode": "mesh"}), ("graph", {"adjacency": [[0, 1]]}),
    ("faults", {"gain": [{"kind": "loss", "value": -0.5}]}),
    ("faults", {"gain": [{"kind": "los", "value": 0.5}]}),
    ("faults", {"gain": [{"kind": "loss", "value": 0.5, "agents": [9]}]}),
    ("faults", {"gain": [{"kind": "loss", "onset": 5.0, "end": 1.0}]}),
    ("faults", {"bias": [{"kind": "constant", "value": "big"}]}),
    ("attacks", {"channel": [{"kind": "gain", "gain": 0.0}]}),
    ("attacks", {"dos": {"duty_cycle": 1.5}}), ("attacks", {"sensor": "all"}),
    ("reward", {"error_cap": -1.0}), ("reward", {"team_weight": 2.0}),
    ("initial_state", {"values": [[0.1, 0.2]]}),
]  # fmt: skip


@pytest.mark.parametrize(("key", "value"), BAD_VALUES)
def test_every_invalid_field_raises_the_config_error(key, value):
    data = make_scenario("paper-fault-attack").to_dict()
    data[key] = value
    with pytest.raises(ScenarioError):
        mas_envs.Scenario.from_dict(data)


@FUZZ
@given(data=scenario_data(), key=st.sampled_from([k for k, _ in BAD_VALUES]),
       junk=st.one_of(st.text(max_size=3), st.none(), st.lists(finite, max_size=2),
                      st.floats(allow_nan=True), st.integers(-5, 0)))  # fmt: skip
def test_random_junk_in_any_field_raises_only_the_config_error(data, key, junk):
    data[key] = junk
    try:
        sc = mas_envs.Scenario.from_dict(data)
    except ScenarioError:
        return  # the expected outcome for junk
    # some junk is valid (e.g. an empty list of faults): then it must simulate
    env = parallel_env(sc)
    obs, _ = env.reset(seed=0)
    assert all(np.all(np.isfinite(o)) for o in obs.values())


EXAMPLE_SCENARIOS = sorted(
    (Path(__file__).resolve().parents[1] / "examples" / "scenarios").glob("*.yaml")
)


@pytest.mark.parametrize("path", EXAMPLE_SCENARIOS, ids=lambda p: p.stem)
def test_every_example_scenario_loads_under_its_file_name_and_steps(path):
    """The training scenarios the docs' commands name: each loads, is named after its file,
    and an episode of it resets and steps to finite observations."""
    sc = make_scenario(str(path))
    assert sc.name == path.stem
    env = parallel_env(sc)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step({a: np.zeros(1, np.float32) for a in env.agents})
    assert all(np.all(np.isfinite(o)) for o in obs.values())


def test_a_relative_base_file_is_read_from_the_naming_files_folder(tmp_path, monkeypatch):
    """``base: other.yaml`` means the file beside the one that names it, from any cwd."""
    d = tmp_path / "configs"
    (d / "sub").mkdir(parents=True)
    (d / "parent.yaml").write_text("base: paper-fault-attack\noverrides:\n  duration: 3.0\n")
    (d / "sub" / "child.yaml").write_text("base: ../parent.yaml\noverrides:\n  u_max: 40.0\n")
    (tmp_path / "parent.yaml").write_text("base: paper-nominal\n")  # the cwd's decoy
    monkeypatch.chdir(tmp_path)
    sc = make_scenario(str(d / "sub" / "child.yaml"))
    assert sc.duration == 3.0 and sc.u_max == 40.0 and sc.name == "paper-fault-attack"
    monkeypatch.chdir(d / "sub")
    assert make_scenario("child.yaml").duration == 3.0
