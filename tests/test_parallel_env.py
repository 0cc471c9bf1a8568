"""The PettingZoo parallel view (mas_envs/envs/parallel.py): API conformance, spaces, episode
end, the global state, copies out, the decision interval (one held step = k single steps) and
long runs (dropped envs are freed, memory stays flat) (docs/model.md §2, §5, §8)."""

from __future__ import annotations

import gc
import math
import warnings
import weakref

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import parallel_api_test, parallel_seed_test

import mas_envs
from mas_envs import make_scenario, parallel_env
from tests.conftest import AGENTS, DECISION_K, DECISION_SHORT, PRESETS
from tests.helpers import const_actions, leader, mutate_arrays, pd_actions


# ------------------------------------------------------------------------------ API conformance
@pytest.mark.parametrize("name", PRESETS)
def test_pettingzoo_parallel_api(name):
    parallel_api_test(parallel_env(name), num_cycles=300)


@pytest.mark.parametrize("name", PRESETS)
def test_pettingzoo_seed_test(name):
    # num_cycles counts agent-steps per agent: 50 cycles × 4 agents = 200 env steps
    parallel_seed_test(lambda: parallel_env(name), num_cycles=50)


# --------------------------------------------------------------------------------------- spaces
@pytest.mark.parametrize("name", PRESETS)
def test_spaces(name):
    env = parallel_env(name)
    n = env.scenario.n_agents  # 4 (the paper's), 8 for randomized-graph
    assert env.possible_agents == [f"follower_{i}" for i in range(1, n + 1)]
    assert n == 4 or name == "randomized-graph"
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
    for a in env.possible_agents:
        assert obs[a].dtype == np.float32 and obs[a] in env.observation_space(a)


def test_scenario_object_and_overrides_accepted():
    sc = make_scenario("paper-nominal", n_agents=3, random_init=True)
    env = parallel_env(sc)
    assert env.possible_agents == AGENTS[:3]
    obs, _ = env.reset(seed=0)
    assert len(obs) == 3
    env2 = parallel_env("paper-nominal", duration=1.0)
    assert env2.scenario.max_steps == 100


# ---------------------------------------------------------------------------------- episode end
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


# ---------------------------------------------------------------------------------------- state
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


# ----------------------------------------------------------------------------------- copies out
def test_every_array_a_parallel_view_hands_out_is_the_callers():
    def episode(mutate: bool):
        env = parallel_env("paper-fault-attack")
        obs, infos = env.reset(seed=4)
        seen = []
        for _ in range(5):
            if mutate:
                mutate_arrays(obs), mutate_arrays(infos), mutate_arrays({"s": env.state()})
            obs, _, _, _, infos = env.step(const_actions(env, 0.2))
            seen.append((np.stack(list(obs.values())), env.state()))
        return seen

    for (o1, s1), (o2, s2) in zip(episode(False), episode(True)):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(s1, s2)


# ---------------------------------------------------------------------------- decision interval
def _actions(rng, n_agents):
    return rng.uniform(-0.6, 0.6, size=n_agents).astype(np.float32)


@pytest.mark.parametrize("scenario", ["paper-fault-attack", "dos", "direction-switch"])
def test_parallel_env_k_step_equals_k_single_steps(scenario):
    held = parallel_env(scenario, decision_interval=DECISION_K, **DECISION_SHORT)
    single = parallel_env(scenario, **DECISION_SHORT)
    obs_h, _ = held.reset(seed=3)
    obs_s, _ = single.reset(seed=3)
    rng = np.random.default_rng(0)
    n_decisions = 0
    while held.agents:
        a = _actions(rng, len(held.agents))
        act = {ag: a[i : i + 1] for i, ag in enumerate(held.agents)}
        obs_h, r_h, term_h, trunc_h, info_h = held.step(act)
        total = dict.fromkeys(r_h, 0.0)
        for _ in range(DECISION_K):
            obs_s, r_s, term_s, trunc_s, info_s = single.step(act)
            for ag in total:
                total[ag] += r_s[ag]
            if not single.agents:
                break
        n_decisions += 1
        for ag in obs_h:
            np.testing.assert_array_equal(obs_h[ag], obs_s[ag])
            assert r_h[ag] == pytest.approx(total[ag], rel=1e-12, abs=1e-15)
            assert term_h[ag] == term_s[ag] and trunc_h[ag] == trunc_s[ag]
            assert info_h[ag]["time"] == info_s[ag]["time"]
            np.testing.assert_array_equal(info_h[ag]["state"], info_s[ag]["state"])
    assert not single.agents  # both episodes ended at the same step
    assert n_decisions == 4  # 7 + 7 + 7 + 4 control steps
    assert info_s["follower_1"]["time"] == pytest.approx(0.25)


# ------------------------------------------------------------------------------------ long runs
def test_dropped_envs_are_freed():
    refs = []
    for i in range(100):
        env = parallel_env("paper-nominal") if i % 2 else gymnasium.make(mas_envs.GYM_ID)
        env.reset(seed=i)
        if i % 2:
            env.observation_space(env.possible_agents[0])  # spaces once cached envs forever
            env.action_space(env.possible_agents[0])
        refs.append(weakref.ref(env.unwrapped))
        del env
    gc.collect()
    alive = sum(r() is not None for r in refs)
    assert alive == 0, f"{alive} of 100 dropped envs are still alive"


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def _run_parallel_env(n_steps: int) -> list[float]:
    env = parallel_env("dos")  # graph mode + DoS: the most state per step
    obs, _ = env.reset(seed=0)
    zero = {a: np.zeros(1, np.float32) for a in env.possible_agents}
    rss = []
    for k in range(n_steps):
        if not env.agents:
            env.reset()
        env.step(zero)
        if k % (n_steps // 10) == 0:
            gc.collect()
            rss.append(_rss_mb())
    return rss


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/statm"), reason="needs /proc")
@pytest.mark.slow
def test_memory_stays_flat_over_a_long_run():
    rss = _run_parallel_env(50_000)  # 25 episodes
    assert rss[-1] - rss[1] < 5.0, rss  # MB, after the first episode warmed everything up


@pytest.mark.slow
@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/statm"), reason="needs /proc")
def test_memory_stays_flat_over_a_million_steps():
    rss = _run_parallel_env(1_000_000)  # 500 episodes
    assert rss[-1] - rss[1] < 5.0, rss
