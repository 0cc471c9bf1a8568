"""The link-list network (mas_envs.core.network) and the ``local`` graph-mode observation.

The network stores one entry per link; its dense views and the neighbourhood error must equal
a dense computation written here from the model's formula (eq. 3.1), bit for bit on small
graphs, under DoS and on switching graphs; the ``local`` layout must carry the same
information as the ``dense`` one (to float32 precision) at a size that does not depend on N.
"""

from __future__ import annotations

import numpy as np
import pytest

import controllers
import mas_envs
from mas_envs.batched import BatchedCore

DOS = {"mode": "graph", "topology": "erdos-renyi", "p": 0.5, "seed": 3, "pinned": 2}


def _scenario(n=6, layout="dense", **graph):
    g = {"mode": "graph", "topology": "ring", "observation": layout} | graph
    return mas_envs.make_scenario("paper-fault-attack", n_agents=n, random_init=True, graph=g)


def _dense_error(core, x1):
    """ε_i = Σ_j a_ij (x̄_i1 − ŷ_j) + b_i (x̄_i1 − ŷ_r) from the dense views (eq. 3.1)."""
    net = core.network
    yj = net.dense_neighbours()[..., 0]
    return (net.a * (x1[..., None] - yj)).sum(-1) + net.b * (x1 - net.leader[..., 0])


@pytest.mark.parametrize(
    "graph",
    [
        {},
        DOS,
        {"switching": [{"topology": "ring", "dwell": 0.3}, {"topology": "star", "dwell": 0.2}]},
    ],
    ids=["ring", "erdos-renyi", "switching"],
)
def test_link_list_equals_the_dense_formula_bit_for_bit(graph):
    kw = {"topology": None} if graph.get("switching") else {}
    sc = _scenario(**({"topology": "ring"} | graph | kw))
    sc = sc.replace(**{"attacks.dos": {"duty_cycle": 0.4, "mean_duration": 0.2, "per_link": True}})
    core = BatchedCore(sc, 3)
    core.reset(seeds=5)
    u = np.random.default_rng(0).uniform(-1, 1, (60, 3, sc.n_agents))
    stale_seen = 0
    for k in range(60):
        res = core.step(u[k])
        x1 = core.measured()[0][..., 0]
        np.testing.assert_array_equal(core.network.local_error(x1), _dense_error(core, x1))
        lay = core.layout
        e_obs = res.obs[..., lay["error_measured"]][..., 0]
        np.testing.assert_array_equal(e_obs, _dense_error(core, x1).astype(np.float32))
        dense_fresh = core.network.dense_fresh()
        exists = np.zeros_like(dense_fresh)
        exists[..., 0] = core.network.b > 0
        exists[..., 1:] = core.network.a > 0
        assert not np.any(dense_fresh & ~exists)  # only existing links deliver
        stale = (exists & ~dense_fresh).sum(-1)
        np.testing.assert_array_equal(core.network.stale_links(), stale)
        stale_seen += int(stale.sum())
    assert stale_seen > 0  # the DoS attack blocked links


def test_the_local_layout_has_the_same_size_whatever_n():
    sizes = {n: len(range(*[0, max(s.stop for s in _scenario(n, "local").observation_layout.values())]))
             for n in (2, 8, 64, 1024)}  # fmt: skip
    assert len(set(sizes.values())) == 1, sizes
    dense = {n: max(s.stop for s in _scenario(n).observation_layout.values()) for n in (2, 8)}
    assert dense[8] - dense[2] == 6 * 2 + 6 + 6  # N·m + N + (N+1) grow with N


def test_local_fields_are_the_dense_fields_aggregated():
    sc_d = _scenario(8, "dense", **DOS)
    sc_l = sc_d.replace(**{"graph.observation": "local"})
    cd, cl = BatchedCore(sc_d, 2), BatchedCore(sc_l, 2)
    od, ol = cd.reset(seeds=1), cl.reset(seeds=1)
    u = np.random.default_rng(2).uniform(-1, 1, (40, 2, 8))
    for k in range(40):
        ld, ll = cd.layout, cl.layout
        assert "time" in ld and "time" not in ll  # the local layout leaves time out
        for name in ("x_measured", "ref", "error_measured", "u_prev", "leader_weight"):
            np.testing.assert_array_equal(od[..., ld[name]], ol[..., ll[name]])
        a = od[..., ld["neighbour_weights"]].astype(float)
        xs = od[..., ld["neighbour_states"]].astype(float).reshape(2, 8, 8, 2)
        deg = a.sum(-1)
        mean = np.where(
            deg[..., None] > 0, (a[..., None] * xs).sum(-2) / np.maximum(deg, 1)[..., None], 0
        )
        np.testing.assert_allclose(ol[..., ll["neighbour_mean"]], mean, rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(ol[..., ll["in_degree"]][..., 0], deg)
        fresh = od[..., ld["link_fresh"]]
        np.testing.assert_array_equal(ol[..., ll["leader_fresh"]][..., 0], fresh[..., 0])
        n_in = (a > 0).sum(-1)
        share = np.where(n_in > 0, (fresh[..., 1:] * (a > 0)).sum(-1) / np.maximum(n_in, 1), 1.0)
        np.testing.assert_allclose(ol[..., ll["neighbour_fresh"]][..., 0], share, rtol=1e-6)
        od, ol = cd.step(u[k]).obs, cl.step(u[k]).obs


@pytest.mark.parametrize("name", ["adaptive-fuzzy", "pd"])
def test_the_laws_act_alike_on_both_layouts(name):
    """The analytic laws read either layout: the same episode within float32 rounding."""
    sc_d = _scenario(6)
    sc_l = sc_d.replace(**{"graph.observation": "local"})
    errs = []
    for sc in (sc_d, sc_l):
        core = BatchedCore(sc, 2)
        obs = core.reset(seeds=0)
        pol = controllers.make(name, core, n_envs=2)
        e = []
        for _ in range(400):
            res = core.step(pol.act_batch(obs) * sc.u_max)
            obs = res.obs
            e.append(res.tracking_error)
        errs.append(np.array(e))
    assert np.all(np.isfinite(errs[0]))
    np.testing.assert_allclose(errs[1], errs[0], atol=1e-4)


def test_a_large_ring_stores_links_not_a_dense_buffer():
    core = BatchedCore(_scenario(2048, "local"), 2)
    core.reset(seeds=0)
    net = core.network
    assert net.n_links == 2 * 2048  # a leader slot and one ring link per follower
    assert net.neighbours.shape == (2, 2048, 2)
    res = core.step(np.zeros((2, 2048)))
    assert res.obs.shape == (2, 2048, core.obs_dim) and core.obs_dim == 13


def test_followers_without_in_neighbours_see_a_full_share_of_fresh_links():
    """A star (follower 1 the hub, pinned): the hub hears no follower; its neighbour_fresh is 1,
    its neighbour_mean and in_degree 0; the others hear the hub only."""
    core = BatchedCore(_scenario(5, "local", topology="star"), 1)
    obs = core.reset(seeds=0)
    lay = core.layout
    np.testing.assert_array_equal(core.network.n_in, (core.network.a > 0).sum(-1))
    assert obs[0, 0, lay["in_degree"]][0] == 0 and obs[0, 0, lay["neighbour_fresh"]][0] == 1
    np.testing.assert_array_equal(obs[0, 0, lay["neighbour_mean"]], 0)
    assert (obs[0, 1:, lay["in_degree"]] == 1).all()
