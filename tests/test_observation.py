"""The per-follower observation (mas_envs/core/observation.py): its layout, the meaning of
each field at reset and after a step, the deceived measurement inside the attack window, and
in graph mode the last received values held under DoS (docs/model.md §4, §5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mas_envs import parallel_env
from tests.conftest import AGENTS, PAPER_X0, PRESETS
from tests.helpers import const_actions, leader, pd_actions

#: the presets in graph mode
GRAPH_PRESETS = ("dos", "randomized-graph")


# --------------------------------------------------------------------------------------- layout
@pytest.mark.parametrize("name", PRESETS)
def test_layout_covers_the_vector_without_gaps(name):
    env = parallel_env(name)
    lay = env.observation_layout
    for key in ("time", "x_measured", "ref", "error_measured", "u_prev"):
        assert key in lay
    graph_keys = ("neighbour_states", "neighbour_weights", "leader_weight", "link_fresh")
    if name in GRAPH_PRESETS:
        assert all(k in lay for k in graph_keys)
    else:
        assert not any(k in lay for k in graph_keys)
    sl = sorted(lay.values(), key=lambda s: s.start)
    assert sl[0].start == 0
    for prev, nxt in zip(sl, sl[1:]):
        assert prev.stop == nxt.start  # contiguous, no overlap
    assert all(s.step in (None, 1) and s.stop > s.start for s in sl)
    assert sl[-1].stop == env.observation_space(AGENTS[0]).shape[0]
    m = 2
    assert lay["x_measured"].stop - lay["x_measured"].start == m
    assert lay["ref"].stop - lay["ref"].start == m + 1
    if name in GRAPH_PRESETS:
        n = env.core.n_agents
        assert lay["neighbour_states"].stop - lay["neighbour_states"].start == n * m
        assert lay["link_fresh"].stop - lay["link_fresh"].start == n + 1


# -------------------------------------------------------------------------- observation meaning
def test_reset_observation_meaning_paper_nominal():
    env = parallel_env("paper-nominal")
    obs, infos = env.reset(seed=0)
    lay = env.observation_layout
    for i, a in enumerate(AGENTS):
        o = obs[a]
        assert o[lay["time"]][0] == 0.0
        np.testing.assert_array_equal(o[lay["x_measured"]], PAPER_X0[i].astype(np.float32))
        np.testing.assert_allclose(o[lay["ref"]], [0.5, 0.0, -0.125], atol=1e-7)
        assert o[lay["error_measured"]][0] == pytest.approx(PAPER_X0[i, 0] - 0.5, abs=1e-7)
        assert o[lay["u_prev"]][0] == 0.0
        np.testing.assert_array_equal(infos[a]["state"], PAPER_X0[i])
        assert infos[a]["tracking_error"] == pytest.approx(PAPER_X0[i, 0] - 0.5)
    # after a step: time, u_prev and error follow
    obs, *_, infos = env.step(
        {a: np.array([0.1 * (k + 1)], np.float32) for k, a in enumerate(AGENTS)}
    )
    for k, a in enumerate(AGENTS):
        o = obs[a]
        assert o[lay["time"]][0] == pytest.approx(0.01, abs=1e-8)
        assert o[lay["u_prev"]][0] == pytest.approx(0.1 * (k + 1), abs=1e-7)
        np.testing.assert_allclose(o[lay["x_measured"]], infos[a]["state"], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(o[lay["ref"]], leader(0.01), atol=1e-7)
        err = infos[a]["state"][0] - 0.5 * math.cos(0.005)
        assert o[lay["error_measured"]][0] == pytest.approx(err, abs=1e-6)
        assert infos[a]["tracking_error"] == pytest.approx(err, abs=1e-12)


def test_deception_window_paper_fault_attack():
    """x̄ = (1 + 0.1 sin t cos 2t)·x on 10 <= t < 18 (docs/model.md §4), x̄ = x outside."""
    env = parallel_env("paper-fault-attack")
    obs, _ = env.reset(seed=0)
    lay = env.observation_layout
    inside = outside = 0
    max_dev = 0.0
    while env.agents:
        obs, _, _, _, infos = env.step(pd_actions(env, obs))
        t = infos[AGENTS[0]]["time"]
        gamma = 0.1 * math.sin(t) * math.cos(2 * t) if 10.0 <= t < 18.0 - 1e-9 else 0.0
        if 10.0 <= t < 18.0 - 1e-9:
            inside += 1
        elif t < 9.99 or t > 18.01:
            outside += 1
        else:
            continue  # the window edges are checked separately
        for a in AGENTS:
            x = infos[a]["state"]
            want = (1.0 + gamma) * x
            np.testing.assert_allclose(obs[a][lay["x_measured"]], want, rtol=1e-6, atol=1e-7)
            np.testing.assert_allclose(infos[a]["sensor_gain"], gamma, atol=1e-12)
            max_dev = max(max_dev, np.abs(want - x).max())
            # the measured error is computed from the deceived measurement
            e_meas = want[0] - 0.5 * math.cos(0.5 * t)
            assert obs[a][lay["error_measured"]][0] == pytest.approx(e_meas, abs=2e-6)
    assert inside == 800 and outside > 1000  # t = 10.00 .. 17.99
    assert max_dev > 1e-3  # the attack is visible


def test_deception_window_is_half_open_like_every_window():
    """The one window rule (windowed.in_window): the reading at t = 17.9 is deceived, the one at
    t = 18.0 = end is not (the paper's 10 <= t <= 18 on the sampled grid)."""
    env = parallel_env("paper-fault-attack", control_dt=0.1)
    env.reset(seed=0)
    seen = {}
    for _ in range(181):
        _, _, _, _, infos = env.step(const_actions(env, 0.0))
        seen[round(infos[AGENTS[0]]["time"], 6)] = infos[AGENTS[0]]["sensor_gain"][0]
    t = 17.9
    assert seen[17.9] == pytest.approx(0.1 * math.sin(t) * math.cos(2 * t))
    assert seen[10.0] != 0.0 and seen[9.9] == 0.0
    assert seen[18.0] == 0.0


def test_dos_observations_hold_last_received_value():
    env = parallel_env("dos")
    obs, _ = env.reset(seed=4)
    lay = env.observation_layout
    a_ring = np.array([[0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], np.float32)
    pin = np.array([1, 0, 0, 0], np.float32)
    prev = obs
    n_blocked = n_fresh = 0
    for _ in range(400):
        obs, _, _, _, infos = env.step(pd_actions(env, obs))
        t = infos[AGENTS[0]]["time"]
        for i, a in enumerate(AGENTS):
            o = obs[a]
            np.testing.assert_array_equal(o[lay["neighbour_weights"]], a_ring[i])
            assert o[lay["leader_weight"]][0] == pin[i]
            fresh = o[lay["link_fresh"]]
            assert set(np.unique(fresh)) <= {0.0, 1.0}
            nb = o[lay["neighbour_states"]].reshape(4, 2)
            prev_nb = prev[a][lay["neighbour_states"]].reshape(4, 2)
            for j in range(4):
                if a_ring[i, j] == 0:
                    assert fresh[j + 1] == 0 and np.all(nb[j] == 0)
                elif fresh[j + 1] == 1:
                    n_fresh += 1  # delivered now: the neighbour's current measurement
                    np.testing.assert_array_equal(nb[j], obs[AGENTS[j]][lay["x_measured"]])
                else:
                    n_blocked += 1  # under DoS: hold the last received value
                    np.testing.assert_array_equal(nb[j], prev_nb[j])
            if pin[i] == 0:
                assert fresh[0] == 0 and np.all(o[lay["ref"]] == 0)
            elif fresh[0] == 1:
                np.testing.assert_allclose(o[lay["ref"]], leader(t), atol=1e-7)
            else:
                np.testing.assert_array_equal(o[lay["ref"]], prev[a][lay["ref"]])
            # ε_i = Σ_j a_ij (x̄_i1 - ŷ_j) + b_i (x̄_i1 - ŷ_r) from the received values
            x1 = o[lay["x_measured"]][0]
            eps = (a_ring[i] * (x1 - nb[:, 0])).sum() + pin[i] * (x1 - o[lay["ref"]][0])
            assert o[lay["error_measured"]][0] == pytest.approx(eps, abs=1e-5)
            assert infos[a]["links_blocked"] == int(a_ring[i].sum() + pin[i] - fresh.sum())
        prev = obs
    assert n_blocked > 20 and n_fresh > 200  # both cases exercised
