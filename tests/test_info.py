"""The step info (mas_envs/envs/info.py): its content against the model's formulas, the same
keys and types at reset and step, and one info rule for the parallel and Gymnasium views
(docs/model.md §4, §10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mas_envs
from mas_envs import parallel_env
from tests.conftest import AGENTS
from tests.helpers import const_actions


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


@pytest.mark.parametrize(
    "scenario", ["paper-fault-attack", "dos", "examples/scenarios/robust-dos.yaml"]
)
def test_agent_infos_are_step_info_split_per_follower(scenario):
    """The ParallelEnv's per-follower infos (built in one pass) are :func:`step_info` split per
    follower: the same keys in the same order, equal values of the same types, fresh arrays."""
    from mas_envs.envs.info import INFO_KEYS, agent_infos, step_info

    core = mas_envs.BatchedCore(mas_envs.make_scenario(scenario), n_envs=3)
    core.reset(seeds=[0, 1, 2])
    rng = np.random.default_rng(0)
    for k in range(40):
        res = core.step(rng.uniform(-20, 20, (3, core.n_agents)))
        if k % 13:
            continue
        for e in range(3):
            whole = step_info(core, res, e)
            split = agent_infos(core, res, e)
            assert len(split) == core.n_agents
            for i, info in enumerate(split):
                assert tuple(info) == INFO_KEYS
                for key in INFO_KEYS:
                    want = whole[key]
                    want = want[i] if isinstance(want, np.ndarray) else want
                    want = want.item() if isinstance(want, np.generic) else want
                    assert type(info[key]) is type(want), key
                    np.testing.assert_array_equal(info[key], want, err_msg=key)
            split[0]["state"][:] = 99.0  # the caller's to mutate
            assert not np.any(res.state == 99.0) and not np.any(core.x == 99.0)
