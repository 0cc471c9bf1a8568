"""The Gymnasium view (mas_envs/envs/gym_view.py): Gymnasium's and SB3's env checkers,
``gymnasium.make``, episode end, keyword errors, copies out, and the decision interval through
``make`` (docs/model.md §2, §5)."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces

import mas_envs
from mas_envs import parallel_env
from tests.conftest import AGENTS, DECISION_K, DECISION_SHORT, PAPER_X0, PRESETS
from tests.helpers import const_actions, mutate_arrays


# ------------------------------------------------------------------------------ API conformance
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


# ---------------------------------------------------------------------------------- episode end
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


# -------------------------------------------------------------------------------------- clients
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


# ----------------------------------------------------------------------------------- copies out
def test_every_array_the_gymnasium_view_hands_out_is_the_callers():
    def episode(mutate: bool):
        env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario="paper-fault-attack")
        obs, info = env.reset(seed=4)
        seen = []
        for _ in range(5):
            if mutate:
                mutate_arrays({"o": obs}), mutate_arrays(info)
            obs, _, _, _, info = env.step(np.full(4, 0.2, np.float32))
            seen.append((obs.copy(), info["state"].copy()))
        return seen

    for (o1, s1), (o2, s2) in zip(episode(False), episode(True)):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(s1, s2)


# ---------------------------------------------------------------------------- decision interval
def test_gymnasium_view_takes_decision_interval_through_make():
    held = gymnasium.make(
        mas_envs.GYM_ID, scenario="severe-fault", decision_interval=DECISION_K, **DECISION_SHORT
    )
    single = gymnasium.make(mas_envs.GYM_ID, scenario="severe-fault", **DECISION_SHORT)
    held.reset(seed=1)
    single.reset(seed=1)
    rng = np.random.default_rng(1)
    done = False
    while not done:
        a = rng.uniform(-0.5, 0.5, size=4).astype(np.float32)
        obs_h, r_h, term, trunc, _ = held.step(a)
        total = 0.0
        for _ in range(DECISION_K):
            obs_s, r_s, term_s, trunc_s, _ = single.step(a)
            total += r_s
            if term_s or trunc_s:
                break
        np.testing.assert_array_equal(obs_h, obs_s)
        assert r_h == pytest.approx(total, rel=1e-12)
        assert (term, trunc) == (term_s, trunc_s)
        done = term or trunc
