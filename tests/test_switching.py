"""Time-varying communication graphs (mas_envs/core/switching.py, docs/model.md §5.2): a cycle
of graphs switches at its stated times and a link that leaves the graph holds its last value; a
random switch is the same for the same seed; a constant time-varying graph gives the static
graph's bits; bad input is refused in one line; the ``randomized-graph`` preset draws one
graph per episode from the env's seed and the adaptive fuzzy controller tracks on it; the YAML
shapes of docs/model.md §5.2 build."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from mas_envs import BatchedCore, Scenario, ScenarioError, make_scenario
from mas_envs.core import topology as T
from tests.conftest import ROOT
from tests.helpers import assert_same_snapshot

RING = T.ring(4)  # follower i receives from i-1 (mod 4); follower 1 pinned
STAR = T.star(4)  # followers 2..4 receive from follower 1 (pinned)
#: the ring for 7 control steps (0.07 s), then the star for 3 (0.03 s), cycled (period 0.1 s)
CYCLE = [{"topology": "ring", "dwell": 0.07}, {"topology": "star", "dwell": 0.03}]
YAML = """
name: switching-example
graph:
  mode: graph
  switching:
    - {topology: ring, dwell: 0.07}
    - {topology: star, dwell: 0.03}
"""


def _graph(**switching) -> Scenario:
    return make_scenario("paper-nominal", **{"graph.mode": "graph", **switching})


def _field(core, obs, name):
    return obs[..., core.layout[name]]


def test_a_two_graph_cycle_switches_at_its_stated_times():
    sc = _graph(**{"graph.switching": CYCLE})
    assert Scenario.from_yaml(YAML).graph == sc.graph  # the documented shape
    core = BatchedCore(sc, 2)
    obs = core.reset(seeds=0)
    for k in range(41):
        ring = k % 10 < 7  # t_k = k·0.01 s: the star from 0.07 s to 0.1 s, every 0.1 s
        a, b = RING if ring else STAR
        np.testing.assert_array_equal(core.a, np.broadcast_to(a, (2, 4, 4)), err_msg=f"k={k}")
        np.testing.assert_array_equal(core.b, np.broadcast_to(b, (2, 4)))
        np.testing.assert_array_equal(_field(core, obs, "neighbour_weights"), core.a)
        fresh = _field(core, obs, "link_fresh")[0]
        np.testing.assert_array_equal(fresh[:, 1:], a > 0)  # only the links in force deliver
        obs = core.step(np.zeros((2, 4))).obs


def test_a_follower_whose_only_in_link_leaves_holds_its_last_value():
    # follower 3 hears only follower 2 in the ring and only follower 1 in the star
    core = BatchedCore(_graph(**{"graph.switching": CYCLE}), 1)
    obs = core.reset(seeds=0)
    x, held = [], []
    for _ in range(12):
        x.append(_field(core, obs, "x_measured")[0].copy())  # (N, m)
        held.append(_field(core, obs, "neighbour_states")[0, 2].reshape(4, 2).copy())
        obs = core.step(np.full((1, 4), 0.5)).obs
    for k in range(12):
        if k in (7, 8, 9):  # the star: the link 2 -> 3 is absent, 3 holds x̄_2 of step 6
            np.testing.assert_array_equal(held[k][1], x[6][1])
            assert not np.array_equal(x[k][1], x[6][1])  # while follower 2 moves on
            np.testing.assert_array_equal(held[k][0], x[k][0])  # the hub's link delivers
        else:  # the ring: 3 receives x̄_2 of this step
            np.testing.assert_array_equal(held[k][1], x[k][1])
        if k <= 6:  # follower 1 has not sent to follower 3 yet
            np.testing.assert_array_equal(held[k][0], 0.0)
        elif k >= 10:  # ... and after the star it holds what it received at step 9
            np.testing.assert_array_equal(held[k][0], x[9][0])


def test_the_neighbourhood_error_uses_the_graph_in_force():
    core = BatchedCore(_graph(**{"graph.switching": CYCLE}), 1)
    core.reset(seeds=0)
    for _ in range(7):
        obs = core.step(np.zeros((1, 4))).obs
    x1 = _field(core, obs, "x_measured")[0, :, 0]
    eps = _field(core, obs, "error_measured")[0, :, 0]
    np.testing.assert_allclose(eps[1:], x1[1:] - x1[0], rtol=1e-6)  # the star: 2..4 hear 1


def test_dos_blocks_only_the_links_in_force_and_counts_them():
    sc = _graph(**{"graph.switching": CYCLE,
                   "attacks.dos": {"intervals": [[0.0, 1.0]], "per_link": True}})  # fmt: skip
    core = BatchedCore(sc, 1)
    # one DoS schedule per link of either graph: the ring's 4, the star's 1 -> 3 and 1 -> 4, and
    # the leader's link to follower 1
    assert core.network.n_groups == 4 + 2 + 1
    core.reset(seeds=0)
    for k in range(1, 10):
        core.step(np.zeros((1, 4)))
        # every link in force is blocked: the ring's 4 + the leader, or the star's 3 + leader
        assert core.network.stale_links()[0].sum() == (5 if k % 10 < 7 else 4)


def test_a_random_switch_is_the_same_for_the_same_seed():
    spec = {"topology": "erdos-renyi", "p": 0.5, "tau": 0.05, "seed": 3}
    yaml = "graph: {mode: graph, switching: {topology: erdos-renyi, p: 0.5, tau: 0.05, seed: 3}}"
    assert Scenario.from_yaml(yaml).graph == _graph(**{"graph.switching": spec}).graph

    def sequence(seed):
        core = BatchedCore(_graph(**{"graph.switching": {**spec, "seed": seed}}), 2)
        core.reset(seeds=0)
        out = [core.a[0].copy()]
        for _ in range(30):
            core.step(np.zeros((2, 4)))
            np.testing.assert_array_equal(core.a[0], core.a[1])  # scenario data: every env
            out.append(core.a[0].copy())
        return np.array(out)

    first = sequence(3)
    np.testing.assert_array_equal(sequence(3), first)
    assert not np.array_equal(sequence(4), first)
    for k, a in enumerate(first):  # draw j = k // 5 from 0.05·j s on, its own seed
        want, b = T.generate("erdos-renyi", 4, 1, None, 0.5, 3 + T.MAX_DRAWS * (k // 5))
        np.testing.assert_array_equal(a, want)
        assert T.has_spanning_tree(a, b)
    assert len({a.tobytes() for a in first}) > 3  # the draws differ


@pytest.mark.parametrize("preset", ["dos", "paper-nominal"])
def test_a_constant_time_varying_graph_gives_the_static_graphs_bits(preset):
    """The per-env path (the graph read every step) against the static one, DoS included."""
    mode = {"graph.mode": "graph"}
    static = make_scenario(preset, **mode)
    assert static.to_dict()["graph"] == {"mode": "graph", "adjacency": [], "pinning": []}
    varying = make_scenario(preset, **mode, **{"graph.switching": [
        {"topology": "ring", "dwell": 0.03}, {"dwell": 0.05}]})  # fmt: skip

    def run(sc):
        core = BatchedCore(sc, 3)
        obs = core.reset(seeds=5)
        out = [obs]
        for _ in range(200):
            eps = _field(core, obs, "error_measured")[..., 0]
            res = core.step(-8.0 * eps - 4.0 * _field(core, obs, "x_measured")[..., 1])
            obs = res.obs
            out += [res.obs, res.state, res.reward, core.network.stale_links()]
        return out

    for got, want in zip(run(varying), run(static), strict=True):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize(
    "override, named",
    [
        ({"graph.switching": [{"topology": "ring", "dwell": -1.0}]},
         r"graph\.switching\[0\]: dwell = -1\.0 is out of range"),
        ({"graph.switching": [{"topology": "ring", "dwell": 0.0}]}, r"dwell = 0\.0"),
        ({"graph.switching": [{"topology": "ring"}]}, r"graph\.switching\[0\]: dwell is missing"),
        ({"graph.switching": {"topology": "erdos-renyi", "p": 0.4, "tau": 0.0}},
         r"graph\.switching: tau = 0\.0 is out of range"),
        ({"graph.switching": {"topology": "erdos-renyi", "p": 0.4, "tau": -1.0}}, r"tau = -1\.0"),
        ({"graph.switching": {"topology": "erdos-renyi", "p": 0.4}}, r"tau is missing"),
        ({"graph.switching": {"topology": "ring", "tau": 1.0}}, r"draws the same graph"),
        ({"graph.switching": [{"topology": "ring", "dwell": 1.0},
                              {"adjacency": [[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1],
                                             [0, 0, 1, 0]], "dwell": 1.0}]},
         r"graph\.switching\[1\]: graph has no spanning tree.*follower_3, follower_4"),
        ({"graph.switching": {"topology": "erdos-renyi", "p": 0.0, "tau": 1.0}},
         r"graph\.switching \(draw 0\).*no draw of seeds 0\.\.99"),
        ({"graph.switching": [{"topology": "star", "pinned": 7, "dwell": 1.0}]},
         r"graph\.switching\[0\]: graph\.pinned = 7"),
        ({"graph.switching": [{"topology": "ring", "dwel": 1.0}]}, r"did you mean 'dwell'"),
        ({"graph.switching": "ring"}, r"graph\.switching must be a list or a mapping"),
        ({"graph.switching": []}, r"graph\.switching is an empty list"),
        ({"graph.switching": [{"dwell": 1.0}], "graph.topology": "ring"},
         r"graph\.switching and graph\.topology are both given"),
        ({"graph.switching": [{"dwell": 1.0}], "graph.mode": "global"},
         r"graph\.switching needs graph mode = 'graph'"),
        ({"graph.randomize": {"topologies": [{"topology": "ring"}]}, "graph.mode": "global"},
         r"graph\.randomize needs graph mode = 'graph'"),
        ({"graph.randomize": {"topologies": [{"topology": "ring"}]},
          "graph.switching": [{"dwell": 1.0}]}, r"graph\.switching and graph\.randomize"),
        ({"graph.randomize": {"topologies": []}}, r"graph\.randomize: topologies is empty"),
        ({"graph.randomize": {"topologies": [{"topology": "ring"}], "pinned": [1, 5]}},
         r"graph\.randomize: graph\.pinned = 5"),
        ({"graph.randomize": {"topologies": [{"topology": "random-regular"}]}},
         r"needs graph\.degree"),
    ],
)  # fmt: skip
def test_bad_switching_input_is_refused_in_one_line(override, named):
    with pytest.raises(ScenarioError, match=named) as err:
        make_scenario("dos", **override)
    assert "\n" not in str(err.value)


# ---------------------------------------------------------------------- randomized-graph
def _graphs(core):
    return [(core.a[e].copy(), core.b[e].copy()) for e in range(core.n_envs)]


def test_randomized_graph_draws_a_graph_per_episode_from_the_seed():
    sc = make_scenario("randomized-graph")
    assert sc.n_agents == 8 and sc.graph.mode == "graph" and sc.random_init
    core = BatchedCore(sc, 12)
    core.reset(seeds=0)
    drawn = _graphs(core)
    links = set()
    for a, b in drawn:
        assert T.has_spanning_tree(a, b) and 1 <= b.sum() <= 3
        assert np.all(np.diag(a) == 0) and set(np.unique(a)) <= {0.0, 1.0}
        links.add(int(a.sum()))
    assert {8, 16} <= links and max(links) > 16  # ring, 2-regular and Erdős-Rényi draws
    assert len({(a.tobytes(), b.tobytes()) for a, b in drawn}) == 12  # every seed its own
    one = BatchedCore(sc, 1)
    one.reset(seeds=[5])
    np.testing.assert_array_equal(one.a[0], drawn[5][0])  # env e reset with s + e, as alone
    np.testing.assert_array_equal(one.b[0], drawn[5][1])
    core.reset(seeds=0)
    for (a, b), (a0, b0) in zip(_graphs(core), drawn):
        np.testing.assert_array_equal(a, a0)
        np.testing.assert_array_equal(b, b0)
    core.reset(seeds=100)
    assert all(not np.array_equal(a, a0) for (a, _), (a0, _) in zip(_graphs(core), drawn))
    # the graph stays for the episode and the observation carries it
    obs = core.step(np.zeros((12, 8))).obs
    np.testing.assert_array_equal(_field(core, obs, "neighbour_weights"), core.a)
    np.testing.assert_array_equal(_field(core, obs, "leader_weight")[..., 0], core.b)


def test_randomized_graph_snapshot_restores_the_graphs_in_force():
    core = BatchedCore(make_scenario("randomized-graph"), 2)
    core.reset(seeds=0)
    snap = core.snapshot()
    core.reset(seeds=9)
    core.restore(snap)
    assert_same_snapshot(core.snapshot(), snap)
    first = core.step(np.zeros((2, 8))).obs
    core.restore(snap)
    np.testing.assert_array_equal(core.step(np.zeros((2, 8))).obs, first)


def test_adaptive_fuzzy_runs_an_episode_of_randomized_graph_without_divergence():
    from training.evaluation.rollout import rollout

    r = rollout("adaptive-fuzzy", "randomized-graph", [0, 1, 2])
    assert not r.diverged.any()
    assert np.all(np.isfinite(r.error)) and np.abs(r.error[..., -200:]).max() < 1.0


def test_the_documented_yaml_shapes_build():
    text = (ROOT / "docs" / "model.md").read_text().split("### 5.2", 1)[1]
    block = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    docs = [yaml.safe_load(d) for d in block.split("---\n")]
    kinds = []
    for d in docs:
        sc = Scenario.from_dict({"random_init": True, **d})
        core = BatchedCore(sc, 2)
        core.reset(seeds=0)
        core.step(np.zeros((2, 4)))
        g = sc.graph
        kinds.append(type(g.switching).__name__ if g.switching is not None else "randomize")
    assert kinds == ["tuple", "RandomSwitching", "randomize"]
