"""The scenario presets (mas_envs/presets.py): their names and order, each builds and is
consistent, their contents are the model's, the random-direction draws, an unknown name's hint,
and a YAML file holding a preset with overrides (docs/model.md §8)."""

from __future__ import annotations

import numpy as np
import pytest

import mas_envs
from mas_envs import Scenario, ScenarioError, make_scenario
from mas_envs.core.faults import LossOfEffectiveness, SinusoidalBias, SinusoidalGain
from tests.conftest import PRESETS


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
        "randomized-graph",
    ]


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_builds_and_is_consistent(name):
    sc = make_scenario(name)
    assert isinstance(sc, Scenario)
    assert sc.name == name
    assert sc.description
    n = 8 if name == "randomized-graph" else 4  # every other preset: the paper's 4 followers
    assert sc.n_agents == n and sc.order == 2
    assert sc.control_dt == 0.01 and sc.sim_dt == 0.01 and sc.duration == 20.0
    assert sc.integrator == "rk6" and sc.substeps == 1 and sc.max_steps == 2000
    assert sc.agents == [f"follower_{i}" for i in range(1, n + 1)]
    # a core can be built from it (graph, faults, attacks compile)
    core = mas_envs.BatchedCore(sc, 2)
    obs = core.reset(seeds=0)
    assert obs.shape == (2, n, core.obs_dim)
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
    rg = make_scenario("randomized-graph")
    assert rg.graph.mode == "graph" and rg.n_agents == 8 and rg.random_init
    assert [(c.topology, c.degree, c.p) for c in rg.graph.randomize.topologies] == [
        ("ring", None, None), ("random-regular", 2, None), ("erdos-renyi", None, 0.5)]  # fmt: skip
    assert rg.graph.randomize.pinned == (1, 3)
    assert rg.faults == make_scenario("randomized").faults
    assert rg.attacks == make_scenario("randomized").attacks


def test_unknown_preset_has_hint():
    with pytest.raises(ScenarioError, match=r"papr-nominal.*did you mean 'paper-nominal'"):
        make_scenario("papr-nominal")


# ------------------------------------------------------------ a preset with overrides in a file
def test_yaml_base_with_overrides(tmp_path):
    f = tmp_path / "cell.yaml"
    f.write_text("base: severe-fault\noverrides:\n  faults.gain[0].value: 0.25\n"
                 "  attacks.sensor[0].amplitude: 0.1\n")  # fmt: skip
    sc = make_scenario(str(f))
    assert sc.faults.gain[0].value == 0.25 and sc.name == "severe-fault"
    f.write_text("base: severe-fault\nextra: 1\n")
    with pytest.raises(ScenarioError, match="takes only 'base' and 'overrides'"):
        make_scenario(str(f))
