"""The PettingZoo and Gymnasium facades: API conformance, spaces, observation meaning, info,
action scaling, episode end, rendering (docs/model.md §2, §4, §5, §8)."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import parallel_api_test, parallel_seed_test

import mas_envs
from mas_envs import make_scenario, parallel_env
from tests.conftest import AGENTS, PAPER_X0, PRESETS


def const_actions(env, value):
    return {a: np.array([value], np.float32) for a in env.agents}


def leader(t):
    return np.array(
        [0.5 * math.cos(0.5 * t), -0.25 * math.sin(0.5 * t), -0.125 * math.cos(0.5 * t)]
    )


def pd_actions(env, obs, kp=5.0, kd=3.0):
    """A simple stabilising policy on the observation (keeps long rollouts bounded)."""
    lay = env.observation_layout
    out = {}
    for a in env.agents:
        o = obs[a]
        x = o[lay["x_measured"]]
        r = o[lay["ref"]]
        u = r[2] - kp * (x[0] - r[0]) - kd * (x[1] - r[1]) - 2.0 * x[0]
        out[a] = np.array([np.clip(u / 50.0, -1, 1)], np.float32)
    return out


# --------------------------------------------------------------------------- API conformance
@pytest.mark.parametrize("name", PRESETS)
def test_pettingzoo_parallel_api(name):
    parallel_api_test(parallel_env(name), num_cycles=300)


@pytest.mark.parametrize("name", PRESETS)
def test_pettingzoo_seed_test(name):
    # num_cycles counts agent-steps per agent: 50 cycles × 4 agents = 200 env steps
    parallel_seed_test(lambda: parallel_env(name), num_cycles=50)


@pytest.mark.parametrize("name", PRESETS)
def test_gymnasium_and_sb3_env_checkers(name):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario=name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # unbounded Box warnings are expected
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_gymnasium_make_after_import():
    assert mas_envs.GYM_ID in gymnasium.registry
    env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario="paper-nominal")
    obs, info = env.reset(seed=3)
    assert obs.shape == (32,) and obs.dtype == np.float32
    assert env.action_space == spaces.Box(-1.0, 1.0, (4,), np.float32)
    np.testing.assert_array_equal(info["state"], PAPER_X0)
    obs2, r, term, trunc, info = env.step(np.zeros(4, np.float32))
    assert isinstance(r, float) and r < 0
    assert term is False and trunc is False
    assert obs2.shape == (32,) and info["time"] == pytest.approx(0.01)
    # the Gymnasium observation is the per-follower observations concatenated
    penv = parallel_env("paper-nominal")
    pobs, _ = penv.reset(seed=3)
    pobs, prew, *_ = penv.step(const_actions(penv, 0.0))
    np.testing.assert_array_equal(obs2, np.concatenate([pobs[a] for a in AGENTS]))
    assert r == pytest.approx(np.mean(list(prew.values())), rel=1e-12)
    # overrides pass through gymnasium.make
    env = gymnasium.make(
        "mas_envs/LeaderFollower-v0", scenario="paper-nominal", n_agents=2, random_init=True
    )
    assert env.action_space.shape == (2,)


def test_versioned_entry_point():
    from mas_envs import leader_follower_v0

    env = leader_follower_v0.parallel_env("paper-nominal")
    assert env.possible_agents == AGENTS
    assert env.metadata["name"] == "leader_follower_v0"


# --------------------------------------------------------------------------- spaces & layout
@pytest.mark.parametrize("name", PRESETS)
def test_spaces(name):
    env = parallel_env(name)
    assert env.possible_agents == AGENTS
    dim = max(s.stop for s in env.observation_layout.values())
    for a in env.possible_agents:
        act = env.action_space(a)
        assert act == spaces.Box(-1.0, 1.0, (1,), np.float32)
        assert act.dtype == np.float32
        assert env.action_space(a) is act
        obs_sp = env.observation_space(a)
        assert env.observation_space(a) is obs_sp
        assert isinstance(obs_sp, spaces.Box) and obs_sp.dtype == np.float32
        assert obs_sp.shape == (dim,)
    with pytest.raises(KeyError, match="follower_9"):
        env.observation_space("follower_9")
    obs, _ = env.reset(seed=0)
    for a in AGENTS:
        assert obs[a].dtype == np.float32 and obs[a] in env.observation_space(a)


@pytest.mark.parametrize("name", PRESETS)
def test_layout_covers_the_vector_without_gaps(name):
    env = parallel_env(name)
    lay = env.observation_layout
    for key in ("time", "x_measured", "ref", "error_measured", "u_prev"):
        assert key in lay
    graph_keys = ("neighbour_states", "neighbour_weights", "leader_weight", "link_fresh")
    if name == "dos":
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
    if name == "dos":
        assert lay["neighbour_states"].stop - lay["neighbour_states"].start == 4 * m
        assert lay["link_fresh"].stop - lay["link_fresh"].start == 5


# --------------------------------------------------------------------------- observation meaning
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


def test_info_content_paper_fault_attack():
    env = parallel_env("paper-fault-attack")
    obs, infos = env.reset(seed=0)
    keys = {
        "time", "state", "tracking_error", "u_commanded", "u_applied", "diverged", "gain_fault",
        "bias_fault", "channel_gain", "channel_injection", "sensor_gain", "sensor_injection",
        "links_blocked",
    }  # fmt: skip
    rng = np.random.default_rng(0)
    x_prev = np.stack([infos[a]["state"] for a in AGENTS])
    t_prev = 0.0
    a_prev = dict.fromkeys(AGENTS, 0.0)
    for _ in range(30):
        acts = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        for i, a in enumerate(AGENTS, start=1):
            inf = infos[a]
            assert keys <= set(inf)
            u = float(acts[a][0]) * 50.0
            rho = 1.0 + 0.3 * math.sin(x_prev[i - 1, 0] + i * t_prev)
            zeta = 0.15 * math.cos(1.5 * t_prev)
            assert inf["u_commanded"] == pytest.approx(u, rel=1e-12)
            assert inf["gain_fault"] == pytest.approx(rho, abs=1e-12)
            assert inf["bias_fault"] == pytest.approx(zeta, abs=1e-12)
            assert inf["u_applied"] == pytest.approx(rho * u + zeta, abs=1e-10)
            assert inf["channel_gain"] == 1.0 and inf["channel_injection"] == 0.0
            assert inf["diverged"] is False and inf["links_blocked"] == 0
            assert inf["time"] == pytest.approx(t_prev + 0.01, abs=1e-12)
            assert inf["tracking_error"] == pytest.approx(
                inf["state"][0] - 0.5 * math.cos(0.5 * inf["time"]), abs=1e-12
            )
            # reward: -Δ (e² + 0.01 (u/u_max)² + 0.5 (Δu/u_max)²) on the true error
            du = u / 50.0 - a_prev[a]
            want = -0.01 * (inf["tracking_error"] ** 2 + 0.01 * (u / 50.0) ** 2 + 0.5 * du**2)
            assert rew[a] == pytest.approx(want, rel=1e-9, abs=1e-15)
            a_prev[a] = u / 50.0
        x_prev = np.stack([infos[a]["state"] for a in AGENTS])
        t_prev = infos[AGENTS[0]]["time"]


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


# --------------------------------------------------------------------------- actions
def test_action_scaling_and_clipping():
    env = parallel_env("paper-nominal")
    env.reset(seed=0)
    values = [0.3, 3.0, -3.0, -0.5]
    _, _, _, _, infos = env.step({a: np.array([v], np.float32) for a, v in zip(AGENTS, values)})
    got = [infos[a]["u_commanded"] for a in AGENTS]
    assert got == pytest.approx([15.0, 50.0, -50.0, -25.0], rel=1e-6)
    # no fault in the nominal preset: applied == commanded
    assert [infos[a]["u_applied"] for a in AGENTS] == pytest.approx(got, rel=1e-12)
    # clipped action behaves exactly like a = 1
    e1, e2 = parallel_env("paper-nominal"), parallel_env("paper-nominal")
    e1.reset(seed=0)
    e2.reset(seed=0)
    o1, r1, *_ = e1.step(const_actions(e1, 7.5))
    o2, r2, *_ = e2.step(const_actions(e2, 1.0))
    assert all(np.array_equal(o1[a], o2[a]) for a in AGENTS) and r1 == r2
    # python floats and 0-d arrays are accepted too
    e1.step({a: 0.25 for a in e1.agents})
    _, _, _, _, infos = e2.step({a: np.float64(0.25) for a in e2.agents})
    assert infos[AGENTS[0]]["u_commanded"] == pytest.approx(12.5)


def test_u_max_override_scales_actions():
    env = parallel_env("paper-nominal", u_max=10.0)
    env.reset(seed=0)
    _, _, _, _, infos = env.step(const_actions(env, 0.5))
    assert infos[AGENTS[0]]["u_commanded"] == pytest.approx(5.0)


def test_action_limit_bounds_the_action_space_and_the_command_on_every_view():
    """``action_limit=s``: Box(-s, s) on every view, u = a·u_max inside, clipped to ±s·u_max
    outside; the default (1) is the full actuator range (docs/model.md §2)."""
    from mas_envs.envs.vec_env import MultiAgentVecEnv

    lim = 0.4
    par = parallel_env("paper-nominal", action_limit=lim)
    gym_env = gymnasium.make(mas_envs.GYM_ID, scenario="paper-nominal", action_limit=lim)
    vec = MultiAgentVecEnv("paper-nominal", n_envs=1, action_limit=lim)
    spaces_ = [par.action_space(AGENTS[0]), gym_env.action_space, vec.action_space]
    for space in spaces_:
        assert np.allclose(space.low, -lim) and np.allclose(space.high, lim)
    values = np.array([0.3, 0.9, -3.0, -0.2])
    expected = [15.0, 20.0, -20.0, -10.0]  # 0.3·50 inside; 0.9 and -3 clipped to ±0.4·50
    par.reset(seed=0)
    _, _, _, _, infos = par.step({a: np.array([v], np.float32) for a, v in zip(AGENTS, values)})
    assert [infos[a]["u_commanded"] for a in AGENTS] == pytest.approx(expected, rel=1e-6)
    gym_env.reset(seed=0)
    _, _, _, _, info = gym_env.step(values.astype(np.float32))
    assert info["u_commanded"] == pytest.approx(expected, rel=1e-6)
    vec.reset()
    vec.step(values.astype(np.float32)[:, None])
    assert vec.core.u_prev.reshape(-1) * 50.0 == pytest.approx(expected, rel=1e-6)
    # the default is the whole range, and a bad limit is refused before anything is built
    assert parallel_env("paper-nominal").action_space(AGENTS[0]).high[0] == 1.0
    for bad in (0.0, -0.5, 1.5, float("nan"), "0.4", True):
        with pytest.raises(ValueError, match="action_limit"):
            parallel_env("paper-nominal", action_limit=bad)
        with pytest.raises(ValueError, match="action_limit"):
            MultiAgentVecEnv("paper-nominal", n_envs=1, action_limit=bad)


# --------------------------------------------------------------------------- episode end
def test_truncation_at_duration_removes_all_agents():
    env = parallel_env("paper-fault-attack", control_dt=0.1)
    assert env.scenario.max_steps == 200
    obs, _ = env.reset(seed=0)
    for k in range(1, 201):
        obs, rew, term, trunc, infos = env.step(pd_actions(env, obs))
        assert set(term) == set(AGENTS) and not any(term.values())
        if k < 200:
            assert not any(trunc.values()) and env.agents == AGENTS
    assert all(trunc.values())
    assert env.agents == []
    assert infos[AGENTS[0]]["time"] == pytest.approx(20.0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    # a reset starts a new episode
    env.reset(seed=0)
    assert env.agents == AGENTS


def test_default_truncation_is_2000_steps():
    env = parallel_env("paper-nominal")
    env.reset(seed=0)
    n = 0
    while env.agents:
        _, _, _, trunc, _ = env.step(const_actions(env, 0.0))
        n += 1
    assert n == 2000 and all(trunc.values())


def test_divergence_terminates_every_agent():
    env = parallel_env("paper-nominal", x_limit=1.5)
    env.reset(seed=0)
    n = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step(const_actions(env, 1.0))
        n += 1
        assert n < 200
    assert all(term.values()) and not any(trunc.values())
    assert all(infos[a]["diverged"] is True for a in AGENTS)
    assert max(np.abs(infos[a]["state"]).max() for a in AGENTS) > 1.5
    assert all(np.all(np.isfinite(obs[a])) for a in AGENTS)
    assert all(rew[a] < -10.0 + 1e-3 for a in AGENTS)  # divergence penalty P = 10
    assert env.agents == []


def test_divergence_to_non_finite_state_keeps_obs_finite():
    # ẋ2 = 1e4 x2³ + u blows up to inf/NaN within a couple of control steps
    env = parallel_env(
        "paper-fault-attack",
        x_limit=1e300,
        **{
            "plant.f": [
                [{"kind": "x_sin", "coef": 1.0, "freq": 3.0, "input": 1}],
                [{"kind": "cubic", "coef": 1e4, "input": 2}],
            ]
        },
    )
    env.reset(seed=0)
    n = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        while env.agents:
            obs, rew, term, _, infos = env.step(const_actions(env, 1.0))
            n += 1
            assert n < 50
    assert all(term.values()) and infos[AGENTS[0]]["diverged"] is True
    assert not all(np.all(np.isfinite(infos[a]["state"])) for a in AGENTS)
    for a in AGENTS:
        assert np.all(np.isfinite(obs[a])), obs[a]
        assert obs[a] in env.observation_space(a)
        assert math.isfinite(rew[a])


def test_gym_env_divergence_and_truncation():
    env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario="paper-nominal", x_limit=1.5)
    env.reset(seed=0)
    for _ in range(200):
        obs, r, term, trunc, info = env.step(np.ones(4, np.float32))
        if term or trunc:
            break
    assert term and not trunc and info["diverged"] is True and np.all(np.isfinite(obs))
    env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario="paper-nominal", control_dt=0.1)
    env.reset(seed=0)
    for k in range(200):
        obs, r, term, trunc, info = env.step(np.zeros(4, np.float32))
        assert trunc == (k == 199) and not term


# --------------------------------------------------------------------------- state, render
@pytest.mark.parametrize("name", ["paper-fault-attack", "dos"])
def test_state_matches_state_space(name):
    env = parallel_env(name)
    with pytest.raises(RuntimeError):
        env.state()
    env.reset(seed=1)
    for _ in range(5):
        _, _, _, _, infos = env.step(const_actions(env, 0.2))
    s = env.state()
    assert s.shape == env.state_space.shape and s in env.state_space
    x = np.stack([infos[a]["state"] for a in AGENTS])
    np.testing.assert_array_equal(s[:8], x.ravel())  # the TRUE state
    assert s[8] == pytest.approx(0.05)
    np.testing.assert_allclose(s[9:], leader(0.05), atol=1e-14)


def test_render_rgb_array():
    env = parallel_env("paper-fault-attack", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, *_ = env.step(pd_actions(env, obs))
    img = env.render()
    assert isinstance(img, np.ndarray) and img.dtype == np.uint8
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 5 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20
    # coloured trajectory lines, not only grey axes
    rgb = img.astype(int)
    assert (np.abs(rgb[..., 0] - rgb[..., 2]) > 60).sum() > 100
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("paper-nominal", render_mode="human")
    with pytest.warns(UserWarning, match="render_mode"):
        assert parallel_env("paper-nominal").render() is None


def test_gym_render_rgb_array():
    env = gymnasium.make(
        "mas_envs/LeaderFollower-v0", scenario="paper-nominal", render_mode="rgb_array"
    )
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.full(4, 0.1, np.float32))
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.std() > 5


def test_scenario_object_and_overrides_accepted():
    sc = make_scenario("paper-nominal", n_agents=3, random_init=True)
    env = parallel_env(sc)
    assert env.possible_agents == AGENTS[:3]
    obs, _ = env.reset(seed=0)
    assert len(obs) == 3
    env2 = parallel_env("paper-nominal", duration=1.0)
    assert env2.scenario.max_steps == 100


# ------------------------------------------------------------------------------ clients
def test_reset_and_step_infos_have_the_same_keys_and_types():
    """TorchRL builds its info spec from reset(); step() must not add keys."""
    import gymnasium

    env = parallel_env("dos")
    _, inf0 = env.reset(seed=0)
    _, _, _, _, inf1 = env.step(const_actions(env, 0.1))
    for a in env.possible_agents:
        assert inf0[a].keys() == inf1[a].keys()
        for k in inf0[a]:
            assert type(inf0[a][k]) is type(inf1[a][k]), k
            assert np.shape(inf0[a][k]) == np.shape(inf1[a][k]), k
    assert inf0["follower_1"]["u_commanded"] == 0.0 and inf0["follower_1"]["time"] == 0.0
    genv = gymnasium.make(mas_envs.GYM_ID, scenario="paper-fault-attack")
    _, g0 = genv.reset(seed=0)
    _, _, _, _, g1 = genv.step(np.zeros(4, np.float32))
    assert g0.keys() == g1.keys()
    assert g0["gain_fault"] == pytest.approx(1.0 + 0.3 * np.sin(g0["state"][:, 0]))


def test_both_views_give_the_same_info_keys_and_values():
    """One info rule (mas_envs.envs.info): the Gymnasium view's arrays over followers are the
    parallel env's per-agent values, key for key."""
    import gymnasium

    from mas_envs.envs.info import INFO_KEYS

    env = parallel_env("dos")
    genv = gymnasium.make(mas_envs.GYM_ID, scenario="dos")
    _, inf = env.reset(seed=3)
    _, ginf = genv.reset(seed=3)
    for _ in range(30):  # into the DoS schedule
        _, _, _, _, inf = env.step(const_actions(env, 0.2))
        _, _, _, _, ginf = genv.step(np.full(4, 0.2, np.float32))
    assert tuple(ginf) == INFO_KEYS
    for i, agent in enumerate(env.possible_agents):
        assert tuple(inf[agent]) == INFO_KEYS
        for key in INFO_KEYS:
            mine = ginf[key] if np.ndim(ginf[key]) == 0 else ginf[key][i]
            np.testing.assert_array_equal(inf[agent][key], mine, err_msg=key)


def test_unknown_keyword_is_a_type_error_too():
    """TorchRL's GymEnv passes frameskip=1 and drops it on TypeError."""
    import gymnasium

    with pytest.raises(
        TypeError,
        match="unexpected keyword argument 'frameskip': unknown scenario field 'frameskip'",
    ):
        gymnasium.make(mas_envs.GYM_ID, frameskip=1)
    with pytest.raises(mas_envs.ScenarioError):
        parallel_env("paper-nominal", frameskip=1)


def test_aec_env_and_render_mode_argument():
    from pettingzoo.test import api_test

    from mas_envs import leader_follower_v0

    aec = leader_follower_v0.env("paper-nominal", duration=0.2)
    api_test(aec, num_cycles=30)
    penv = leader_follower_v0.parallel_env("paper-nominal", render_mode="rgb_array", duration=0.2)
    penv.reset(seed=0)
    assert penv.render("rgb_array").ndim == 3  # RLlib's wrapper passes the mode
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        penv.render("human")


# ------------------------------------------------------------------------------ copies out
def _mutate(tree) -> None:
    """Overwrite every array in observations / infos / state in place."""
    if isinstance(tree, dict):
        for v in tree.values():
            _mutate(v)
    elif isinstance(tree, np.ndarray) and tree.size:
        tree[...] = 7.0


def test_every_array_a_parallel_view_hands_out_is_the_callers():
    def episode(mutate: bool):
        env = parallel_env("paper-fault-attack")
        obs, infos = env.reset(seed=4)
        seen = []
        for _ in range(5):
            if mutate:
                _mutate(obs), _mutate(infos), _mutate({"s": env.state()})
            obs, _, _, _, infos = env.step(const_actions(env, 0.2))
            seen.append((np.stack(list(obs.values())), env.state()))
        return seen

    for (o1, s1), (o2, s2) in zip(episode(False), episode(True)):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(s1, s2)


def test_every_array_the_gymnasium_view_hands_out_is_the_callers():
    def episode(mutate: bool):
        env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario="paper-fault-attack")
        obs, info = env.reset(seed=4)
        seen = []
        for _ in range(5):
            if mutate:
                _mutate({"o": obs}), _mutate(info)
            obs, _, _, _, info = env.step(np.full(4, 0.2, np.float32))
            seen.append((obs.copy(), info["state"].copy()))
        return seen

    for (o1, s1), (o2, s2) in zip(episode(False), episode(True)):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(s1, s2)


def test_the_sb3_vec_view_hands_out_copies():
    from mas_envs.envs.vec_env import MultiAgentVecEnv

    venv = MultiAgentVecEnv("paper-fault-attack", n_envs=2)
    venv.seed(1)
    obs = venv.reset()
    obs[...] = 7.0
    venv.step_async(np.zeros(venv.num_envs, np.float32))
    after, *_ = venv.step_wait()
    ref = MultiAgentVecEnv("paper-fault-attack", n_envs=2)
    ref.seed(1)
    ref.reset()
    ref.step_async(np.zeros(ref.num_envs, np.float32))
    np.testing.assert_array_equal(after, ref.step_wait()[0])


def test_the_gymnasium_view_refuses_a_step_after_the_episode_ended():
    env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario="paper-nominal", duration=0.05)
    env = env.unwrapped  # the view itself (the wrappers would refuse on their own)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(4, np.float32))
        done = term or trunc
    x = env.core.x.copy()
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(np.zeros(4, np.float32))
    np.testing.assert_array_equal(env.core.x, x)  # nothing simulated
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))  # a reset starts over
