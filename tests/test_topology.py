"""Named topologies (mas_envs/core/topology.py, docs/model.md §5.1): the generators
against hand-written matrices, the random ones' degrees, density and seeds, the spanning-tree
check, ``graph.topology`` in a scenario (the same trajectories as the explicit ring) and the
one-line refusals of bad graph fields."""

from __future__ import annotations

import numpy as np
import pytest

from mas_envs import BatchedCore, ScenarioError, make_scenario
from mas_envs.core import topology as T
from mas_envs.core.graph import ring_adjacency
from tests.conftest import ROOT

EXAMPLE = ROOT / "examples" / "scenarios" / "graph-random-regular-16.yaml"

# rows are receivers: A[i, j] = 1 when follower i+1 receives from follower j+1
RING_4 = [[0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]
LINE_4 = [[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]
STAR_4 = [[0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]
COMPLETE_4 = [[0, 1, 1, 1], [1, 0, 1, 1], [1, 1, 0, 1], [1, 1, 1, 0]]


# ---------------------------------------------------------------------- fixed topologies
@pytest.mark.parametrize(
    "name, expected",
    [("ring", RING_4), ("line", LINE_4), ("star", STAR_4), ("complete", COMPLETE_4)],
)
def test_fixed_topologies_match_hand_written_matrices(name, expected):
    a, b = T.generate(name, 4)
    np.testing.assert_array_equal(a, np.array(expected, float))
    np.testing.assert_array_equal(b, [1.0, 0.0, 0.0, 0.0])
    assert T.has_spanning_tree(a, b)


def test_ring_is_the_papers_ring_for_n_4():
    # the default graph (empty adjacency and pinning) of the graph-mode preset
    a, b = make_scenario("dos").graph.matrices(4)
    a_t, b_t = make_scenario("dos", **{"graph.topology": "ring"}).graph.matrices(4)
    np.testing.assert_array_equal(a_t, a)
    np.testing.assert_array_equal(b_t, b)
    np.testing.assert_array_equal(a_t, RING_4)
    np.testing.assert_array_equal(ring_adjacency(4), RING_4)


def test_small_n_and_the_pinned_rule():
    assert T.generate("ring", 1)[0].tolist() == [[0.0]]
    assert T.generate("ring", 2)[0].tolist() == [[0.0, 1.0], [1.0, 0.0]]
    assert T.generate("star", 3, pinned=2)[1].tolist() == [1.0, 1.0, 0.0]  # the first k
    sc = make_scenario("dos", **{"graph.topology": "line", "graph.pinned": 3})
    assert sc.graph.matrices(4)[1].tolist() == [1.0, 1.0, 1.0, 0.0]
    # pinned without a topology pins the first k followers of the given (here: default) graph
    sc = make_scenario("dos", **{"graph.pinned": 2})
    assert sc.graph.matrices(4)[1].tolist() == [1.0, 1.0, 0.0, 0.0]


# ---------------------------------------------------------------------- random topologies
@pytest.mark.parametrize("n, degree", [(4, 1), (6, 2), (16, 3), (9, 8)])
def test_random_regular_degrees_and_seeds(n, degree):
    for seed in range(5):
        a, b = T.random_regular(n, degree, seed=seed)
        assert a.sum(axis=1).tolist() == [degree] * n  # every follower receives from `degree`
        assert a.sum(axis=0).tolist() == [degree] * n  # ... and sends to `degree`
        assert np.all(np.diag(a) == 0) and set(np.unique(a)) <= {0.0, 1.0}
        np.testing.assert_array_equal(a, T.random_regular(n, degree, seed=seed)[0])
    draws = {T.random_regular(16, 3, seed=s)[0].tobytes() for s in range(10)}
    assert len(draws) == 10  # seeds give different graphs


def test_random_draws_are_pinned_per_seed():
    # the same seed gives this graph on every machine (numpy's Generator, integer and
    # uniform draws only); a change of numpy's streams shows up here
    a, _ = T.random_regular(6, 2, seed=0)
    assert a.astype(int).tolist() == [
        [0, 1, 0, 0, 1, 0], [1, 0, 0, 0, 0, 1], [0, 1, 0, 0, 1, 0],
        [1, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 1], [0, 0, 1, 1, 0, 0],
    ]  # fmt: skip
    a, _ = T.erdos_renyi(5, 0.5, seed=0)
    assert a.astype(int).tolist() == [
        [0, 1, 1, 1, 0], [0, 0, 0, 0, 0], [0, 1, 0, 1, 0], [1, 0, 0, 0, 1], [1, 1, 0, 0, 0],
    ]  # fmt: skip


def test_erdos_renyi_density_is_p():
    # 200 draws of 10 x 9 ordered pairs: 18 000 Bernoulli(p) links, standard error of the
    # mean density <= 0.0037; the margin 0.02 is more than 5 standard errors
    for p in (0.1, 0.3, 0.7):
        links = [T.erdos_renyi(10, p, seed=s)[0] for s in range(200)]
        assert all(np.all(np.diag(a) == 0) for a in links)
        density = np.mean([a.sum() / (10 * 9) for a in links])
        assert abs(density - p) < 0.02, (p, density)
    assert T.erdos_renyi(6, 1.0)[0].tolist() == T.complete(6)[0].tolist()
    assert T.erdos_renyi(6, 0.0)[0].sum() == 0


def test_a_draw_without_spanning_tree_is_redrawn_with_the_next_seed():
    # seed 0 leaves follower 2 receiving from nobody; seed 1 has a spanning tree
    a0, b0 = T.erdos_renyi(5, 0.5, seed=0)
    assert not T.has_spanning_tree(a0, b0)
    a, b, used = T.draw("erdos-renyi", 5, p=0.5, seed=0)
    assert used == 1
    np.testing.assert_array_equal(a, T.erdos_renyi(5, 0.5, seed=1)[0])
    sc = make_scenario("dos", **{"graph.topology": "erdos-renyi", "graph.p": 0.5})
    np.testing.assert_array_equal(sc.graph.matrices(4)[0], T.draw("erdos-renyi", 4, p=0.5)[0])


def test_no_draw_with_a_spanning_tree_is_refused_naming_topology_parameters_and_seeds():
    over = {"graph.topology": "erdos-renyi", "graph.p": 0.0, "graph.seed": 7}
    with pytest.raises(ScenarioError) as err:
        make_scenario("dos", **over)
    msg = str(err.value)
    assert "\n" not in msg
    assert "'erdos-renyi'" in msg and "p = 0.0" in msg and "pinned = 1" in msg
    assert f"seeds 7..{7 + T.MAX_DRAWS - 1}" in msg
    # every follower pinned: no link needed
    sc = make_scenario("dos", **{**over, "graph.pinned": 4})
    assert sc.graph.matrices(4)[0].sum() == 0


# ---------------------------------------------------------------------- spanning tree
def test_spanning_tree_check_accepts_a_ring_and_refuses_an_isolated_follower():
    a, b = T.ring(4)
    assert T.has_spanning_tree(a, b) and T.unreachable_from_leader(a, b) == []
    iso, b = T.complete(4)
    iso[2, :] = iso[:, 2] = 0.0  # follower 3 neither receives nor sends
    assert not T.has_spanning_tree(iso, b)
    assert T.unreachable_from_leader(iso, b) == [3]
    # an explicit adjacency without a spanning tree is refused, in one line
    with pytest.raises(ScenarioError, match=r"spanning tree.*follower_3") as err:
        make_scenario("dos", **{"graph.adjacency": iso.tolist()})
    assert "\n" not in str(err.value)


# ---------------------------------------------------------------------- scenarios
def _trajectory(sc, steps=300, n_envs=3):
    core = BatchedCore(sc, n_envs)
    obs = core.reset(seeds=11)
    lay = core.layout
    out = [obs.copy()]
    for _ in range(steps):
        eps = obs[..., lay["error_measured"]][..., 0]
        x2 = obs[..., lay["x_measured"]][..., 1]
        res = core.step((-8.0 * eps - 4.0 * x2).astype(float))
        obs = res.obs
        out += [res.obs, res.state, res.reward, res.u_applied]
    return out


def test_topology_ring_gives_the_same_trajectories_as_the_explicit_ring():
    named = make_scenario("dos", **{"graph.topology": "ring"})
    explicit = make_scenario("dos", **{"graph.adjacency": RING_4, "graph.pinning": [1, 0, 0, 0]})
    for got, want in zip(_trajectory(named), _trajectory(explicit), strict=True):
        np.testing.assert_array_equal(got, want)


def test_data_of_a_graph_without_topology_is_unchanged_and_round_trips():
    assert make_scenario("dos").to_dict()["graph"] == {
        "mode": "graph", "adjacency": [], "pinning": []}  # fmt: skip
    sc = make_scenario("dos", **{"graph.topology": "random-regular", "graph.degree": 2,
                                 "graph.seed": 3})  # fmt: skip
    data = sc.to_dict()
    assert data["graph"]["topology"] == "random-regular" and data["graph"]["seed"] == 3
    assert type(sc).from_dict(data) == sc
    back = sc.replace(**{"graph.topology": None, "graph.degree": None, "graph.seed": 0,
                         "graph.adjacency": RING_4})  # fmt: skip
    np.testing.assert_array_equal(back.graph.matrices(4)[0], RING_4)


@pytest.mark.parametrize(
    "override, named",
    [
        ({"graph.topology": "rign"}, r"graph\.topology = 'rign'.*did you mean 'ring'"),
        ({"graph.topology": "random-regular", "graph.degree": 4}, r"graph\.degree = 4"),
        ({"graph.topology": "random-regular", "graph.degree": 9}, r"graph\.degree = 9"),
        ({"graph.topology": "random-regular"}, r"needs graph\.degree"),
        ({"graph.topology": "erdos-renyi", "graph.p": 1.5}, r"graph\.p = 1\.5"),
        ({"graph.topology": "erdos-renyi", "graph.p": -0.1}, r"graph\.p = -0\.1"),
        ({"graph.topology": "erdos-renyi"}, r"needs graph\.p"),
        ({"graph.topology": "ring", "graph.adjacency": RING_4},
         r"graph\.topology and graph\.adjacency are both given"),
        ({"graph.topology": "ring", "graph.pinning": [1, 0, 0, 0]},
         r"graph\.topology and graph\.pinning are both given"),
        ({"graph.pinned": 2, "graph.pinning": [1, 1, 0, 0]},
         r"graph\.pinned and graph\.pinning are both given"),
        ({"graph.topology": "star", "graph.pinned": 5}, r"graph\.pinned = 5"),
        ({"graph.topology": "ring", "graph.degree": 2}, r"graph\.degree is not used"),
        ({"graph.topology": "ring", "graph.seed": 1}, r"graph\.seed is not used"),
        ({"graph.p": 0.5}, r"graph\.p is given without graph\.topology"),
        ({"graph.topology": "erdos-renyi", "graph.p": 0.5, "graph.seed": -1}, r"graph\.seed"),
        ({"graph.adjacency": [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]]},
         r"no spanning tree rooted at the leader: follower_2, follower_3, follower_4"),
        ({"graph.adjacency": [[0, 0, 0, -1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]},
         r"must be finite and >= 0"),
        ({"n_agents": 0}, r"n_agents = 0 is not allowed"),
        ({"graph.observation": "sparse"}, r"graph\.observation = 'sparse'"),
        ({"graph.mode": "global", "graph.observation": "local"}, r"needs graph mode = 'graph'"),
    ],
)  # fmt: skip
def test_bad_graph_fields_are_refused_in_one_line(override, named):
    with pytest.raises(ScenarioError, match=named) as err:
        make_scenario("dos", **override)
    assert "\n" not in str(err.value)


def test_example_random_regular_16_loads_and_steps_in_graph_mode():
    sc = make_scenario(str(EXAMPLE))
    assert sc.name == "graph-random-regular-16" and sc.n_agents == 16
    assert sc.graph.mode == "graph" and sc.graph.topology == "random-regular"
    a, b = sc.graph.matrices(16)
    assert a.sum(axis=1).tolist() == [3.0] * 16 and b.tolist() == [1.0, 1.0] + [0.0] * 14
    core = BatchedCore(sc, 2)
    obs = core.reset(seeds=0)
    assert obs.shape == (2, 16, sc.obs_dim)
    np.testing.assert_array_equal(obs[0, :, core.layout["neighbour_weights"]], a)
    for _ in range(100):
        res = core.step(np.zeros((2, 16)))
    assert np.all(np.isfinite(res.state)) and not res.diverged.any()
    assert np.allclose(res.time, 1.0)
