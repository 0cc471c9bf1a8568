"""Decision interval k: one step of a view built with ``decision_interval=k`` equals k steps of
the k = 1 view under the same held action (rewards summed), per env in the batched VecEnv,
and an evaluated policy (analytic or learned) replays its held action exactly."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import controllers
import mas_envs
from evaluation.rollout import rollout
from mas_envs import make_scenario, parallel_env
from mas_envs.config.validation import ScenarioError, TrainConfigError
from mas_envs.envs.vec_env import MultiAgentVecEnv

K = 7  # does not divide the 25 steps below: the last hold is cut by the time limit
SHORT = {"duration": 0.25}  # 25 control steps


def _actions(rng, n_agents):
    return rng.uniform(-0.6, 0.6, size=n_agents).astype(np.float32)


@pytest.mark.parametrize("scenario", ["paper-fault-attack", "dos", "direction-switch"])
def test_parallel_env_k_step_equals_k_single_steps(scenario):
    held = parallel_env(scenario, decision_interval=K, **SHORT)
    single = parallel_env(scenario, **SHORT)
    obs_h, _ = held.reset(seed=3)
    obs_s, _ = single.reset(seed=3)
    rng = np.random.default_rng(0)
    n_decisions = 0
    while held.agents:
        a = _actions(rng, len(held.agents))
        act = {ag: a[i : i + 1] for i, ag in enumerate(held.agents)}
        obs_h, r_h, term_h, trunc_h, info_h = held.step(act)
        total = dict.fromkeys(r_h, 0.0)
        for _ in range(K):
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


def test_gymnasium_view_takes_decision_interval_through_make():
    held = gymnasium.make(mas_envs.GYM_ID, scenario="severe-fault", decision_interval=K, **SHORT)
    single = gymnasium.make(mas_envs.GYM_ID, scenario="severe-fault", **SHORT)
    held.reset(seed=1)
    single.reset(seed=1)
    rng = np.random.default_rng(1)
    done = False
    while not done:
        a = rng.uniform(-0.5, 0.5, size=4).astype(np.float32)
        obs_h, r_h, term, trunc, _ = held.step(a)
        total = 0.0
        for _ in range(K):
            obs_s, r_s, term_s, trunc_s, _ = single.step(a)
            total += r_s
            if term_s or trunc_s:
                break
        np.testing.assert_array_equal(obs_h, obs_s)
        assert r_h == pytest.approx(total, rel=1e-12)
        assert (term, trunc) == (term_s, trunc_s)
        done = term or trunc


def test_vec_env_ending_env_does_not_cut_the_others_hold():
    """Env 0 saturates and diverges inside its first hold; env 1's hold runs in full and equals
    a VecEnv in which env 0 behaves."""
    sc = make_scenario("paper-fault-attack")
    k = 50
    venv = MultiAgentVecEnv(sc, n_envs=2, decision_interval=k)
    calm = MultiAgentVecEnv(sc, n_envs=2, decision_interval=k)
    ref = parallel_env(sc)
    for v in (venv, calm):
        v.seed(5)
        v.reset()
    ref.reset(seed=5)
    a = np.zeros((8, 1), np.float32)
    a[:4] = 1.0  # env 0: full throttle
    obs, rew, dones, infos = venv.step(a)
    obs_c, rew_c, dones_c, _ = calm.step(np.zeros((8, 1), np.float32))
    assert dones[:4].all() and not dones[4:].any()
    assert infos[0]["diverged"] and not infos[0]["TimeLimit.truncated"]
    np.testing.assert_array_equal(obs[4:], obs_c[4:])
    np.testing.assert_allclose(rew[4:], rew_c[4:], rtol=1e-6)
    # env 0's terminal observation and summed reward are those of the k = 1 env at divergence
    total = np.zeros(4)
    while ref.agents:
        o, r, *_ = ref.step({ag: np.ones(1, np.float32) for ag in ref.agents})
        total += np.array(list(r.values()))
    np.testing.assert_array_equal(infos[0]["terminal_observation"], o["follower_1"])
    np.testing.assert_allclose(rew[:4], total, rtol=1e-6)


def test_core_step_held_counts_steps_per_env():
    core = mas_envs.BatchedCore(make_scenario("paper-nominal", duration=1.5), 3)
    core.reset(seeds=[0, 1, 2])
    u = np.zeros((3, 4))
    u[1] = 50.0  # env 1 diverges within the hold
    res = core.step_held(u, 100)
    assert res.steps_taken[0] == 100 and res.steps_taken[2] == 100
    assert 1 <= res.steps_taken[1] < 100 and res.terminated[1]
    assert res.time[1] == pytest.approx(res.steps_taken[1] * 0.01)
    res = core.step_held(np.zeros((3, 4)), 100)  # 50 steps left before the time limit
    assert res.steps_taken[0] == 50 and res.truncated[0] and res.time[0] == pytest.approx(1.5)


@pytest.mark.parametrize("bad", [0, -2, 1.5, 2.0, True, "3", None])
def test_bad_decision_interval_is_rejected_everywhere(bad):
    from training.config import TrainConfig

    with pytest.raises(ScenarioError, match="decision_interval"):
        parallel_env("paper-nominal", decision_interval=bad)
    with pytest.raises(ScenarioError, match="decision_interval"):
        gymnasium.make(mas_envs.GYM_ID, decision_interval=bad)
    with pytest.raises(ScenarioError, match="decision_interval"):
        MultiAgentVecEnv("paper-nominal", n_envs=1, decision_interval=bad)
    with pytest.raises(TrainConfigError, match="decision_interval"):  # a ConfigError too
        TrainConfig(decision_interval=bad)
    if bad is not None:  # None: the policy's own rate
        with pytest.raises(ScenarioError, match="decision_interval"):
            rollout("pd", "paper-nominal", 1, decision_interval=bad)


def test_compare_cli_rejects_a_bad_decision_interval(tmp_path, capsys):
    from cli.main import main

    assert main(["compare", "--decision-interval", "0", "--out", str(tmp_path / "c")]) == 2
    assert "decision_interval = 0 is not allowed" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["pd", "adaptive-fuzzy", "adaptive-fuzzy-nussbaum"])
def test_rollout_of_a_held_controller_equals_the_held_view(name):
    """rollout(..., decision_interval=k) asks the controller every k steps and holds its
    action: the same trajectory as stepping a view built with decision_interval=k."""
    k = 5
    sc = make_scenario("paper-fault-attack", duration=1.0)
    run = rollout(name, sc, [4], decision_interval=k)
    env = parallel_env(sc, decision_interval=k)
    ctl = controllers.make(name, env, decision_interval=k)
    obs, _ = env.reset(seed=4)
    x1 = []
    while env.agents:
        obs, _, _, _, infos = env.step(ctl.act(obs))
        x1.append([infos[a]["state"][0] for a in env.possible_agents])
    np.testing.assert_array_equal(run.state[0, :, 0, k::k], np.array(x1).T)
    # the action really is held: k equal commands per decision
    u = run.u_commanded[0]
    np.testing.assert_array_equal(u[:, :k], np.repeat(u[:, :1], k, axis=1))
    assert not np.array_equal(u[:, 0], u[:, k])


def test_held_controller_adapts_with_its_own_step():
    """At k the adaptive laws integrate over k·Δ: holding the fuzzy controller 5 steps keeps it
    tracking (SSE within 2x of k = 1) instead of adapting 5x too slowly."""
    sc = make_scenario("paper-fault-attack")
    base = rollout("adaptive-fuzzy", sc, [0]).metrics()["team_steady_state_error"][0]
    held = rollout("adaptive-fuzzy", sc, [0], decision_interval=5)
    assert controllers.make("adaptive-fuzzy", mas_envs.BatchedCore(sc), decision_interval=5).dt == (
        pytest.approx(5 * sc.control_dt)
    )
    assert held.metrics()["team_steady_state_error"][0] < 2 * base
