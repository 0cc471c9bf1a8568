"""research/shaping.py: the shaped training reward is the env's reward plus γ·Φ(o') − Φ(o), with Φ
computed here independently from the observations (the measured ė + λ·e, capped), Φ(o') = 0
after a divergence and Φ(last observation) on the time limit; a run trained with it is refused
by ``mas-envs train``'s loader. Run with ``python -m pytest research/test_shaping.py``."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from shaping import shaped_vec_env  # noqa: E402

from tests.helpers import write_config  # noqa: E402
from training.config import TrainConfig, TrainConfigError, legacy_run_config  # noqa: E402
from training.train import make_vec_env  # noqa: E402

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
    return make_vec_env(plain), shaped_vec_env(make_vec_env, W, LAM)(plain)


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


def test_a_shaped_run_is_refused_and_an_unshaped_one_loads():
    with pytest.raises(TrainConfigError, match="shaping_weight = 1.0"):
        legacy_run_config({"algo": "td3", "shaping_weight": 1.0}, "run/config.yaml")
    assert legacy_run_config({"algo": "td3", "shaping_weight": 0.0, "shaping_rate": 5.0},
                             "run/config.yaml") == {"algo": "td3"}  # fmt: skip
    with pytest.raises(ValueError, match="mode 'shared'"):
        shaped_vec_env(make_vec_env, W, LAM)(TrainConfig(algo="td3", mode="central"))
