"""training.shaping: the shaped training reward is the env's reward plus γ·Φ(o') − Φ(o), with Φ
computed here independently from the observations (the measured ė + λ·e, capped), Φ(o') = 0
after a divergence and Φ(last observation) on the time limit; the option is checked before any
training and is off by default."""

import numpy as np
import pytest

from tests.helpers import write_config
from training.config import TrainConfig, TrainConfigError
from training.train import make_vec_env

W, LAM, GAMMA = 0.7, 4.0, 0.95


def _phi(obs, layout, cap):
    """Φ from the observation layout: −w·min((x̄₂ − ẏ_r + λ·ē)², cap²)."""
    o = np.asarray(obs, np.float64)
    x2 = o[..., layout["x_measured"].start + 1]
    yd = o[..., layout["ref"].start + 1]
    e = o[..., layout["error_measured"].start]
    return -W * np.minimum((x2 - yd + LAM * e) ** 2, cap**2)


def _twins(tmp_path, **overrides):
    """The same seeded VecEnv without and with the shaping (a short episode: 0.05 s)."""
    scen = write_config(
        tmp_path / "s.yaml", base="paper-fault-attack",
        overrides={"duration": 0.05, "random_init": True, **overrides},
    )  # fmt: skip
    plain = TrainConfig(algo="td3", scenario=str(scen), n_envs=2, gamma=GAMMA, decision_interval=1)
    shaped = plain.updated(shaping_weight=W, shaping_rate=LAM)
    return make_vec_env(plain), make_vec_env(shaped)


def test_shaped_reward_is_the_potential_difference_through_an_episode_end(tmp_path):
    base, shaped = _twins(tmp_path)
    layout, cap = base.observation_layout, base.core.scenario.reward.error_cap
    o_base, o = base.reset(), shaped.reset()
    np.testing.assert_array_equal(o_base, o)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(12):  # 5 steps an episode: two time limits and a reset in between
        a = rng.uniform(-1, 1, (base.num_envs, 1)).astype(np.float32)
        base.step_async(a)
        shaped.step_async(a)
        ob, rb, db, ib = base.step_wait()
        os_, rs, ds, is_ = shaped.step_wait()
        np.testing.assert_array_equal(ob, os_)
        np.testing.assert_array_equal(db, ds)
        nxt = _phi(ob, layout, cap)
        for i in np.flatnonzero(db):
            assert ib[i]["TimeLimit.truncated"]
            nxt[i] = _phi(ib[i]["terminal_observation"], layout, cap)
            ends += 1
        want = (rb + GAMMA * nxt - _phi(o, layout, cap)).astype(np.float32)
        np.testing.assert_allclose(rs, want, rtol=1e-6, atol=1e-6)
        assert not np.array_equal(rs, rb)
        o = ob
    assert ends >= 2 * base.num_envs


def test_after_a_divergence_the_potential_is_zero(tmp_path):
    base, shaped = _twins(tmp_path, x_limit=0.05)  # random initial states leave this box at once
    layout, cap = base.observation_layout, base.core.scenario.reward.error_cap
    o = shaped.reset()
    base.reset()
    a = np.zeros((base.num_envs, 1), np.float32)
    base.step_async(a)
    shaped.step_async(a)
    _, rb, db, ib = base.step_wait()
    _, rs, _, _ = shaped.step_wait()
    div = [i for i in np.flatnonzero(db) if not ib[i]["TimeLimit.truncated"]]
    assert div, "no slot diverged"
    for i in div:
        assert rs[i] == pytest.approx(rb[i] - _phi(o, layout, cap)[i], rel=1e-6)


def test_shaping_is_off_by_default_and_checked_before_training():
    assert TrainConfig().shaping_weight == 0 and TrainConfig(algo="td3").shaping_weight == 0
    with pytest.raises(TrainConfigError, match="shaping_weight = -1.0"):
        TrainConfig(shaping_weight=-1.0)
    with pytest.raises(TrainConfigError, match="shaping_rate = 0.0"):
        TrainConfig(shaping_weight=1.0, shaping_rate=0.0)
    with pytest.raises(TrainConfigError, match="needs mode 'shared'"):
        TrainConfig(shaping_weight=1.0, mode="central")
