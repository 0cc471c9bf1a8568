"""Actions at the env boundary (mas_envs/envs/actions.py): scaling by u_max, clipping and
``action_limit`` on every view; rejected inputs (also random ones, hypothesis) raise a clear
error and leave the env exactly as it was."""

from __future__ import annotations

import copy

import gymnasium
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import mas_envs
from mas_envs import BatchedCore, make_scenario, parallel_env
from mas_envs.integrations.vec_env import MultiAgentVecEnv
from tests.conftest import AGENTS, FUZZ
from tests.helpers import assert_same_snapshot, const_actions


def acts(value=0.2, agents=AGENTS):
    return {a: np.array([value * (k + 1) / 4], np.float32) for k, a in enumerate(agents)}


def assert_same_step(out1, out2):
    """Bit-identical (obs, rewards, terminations, truncations, infos) of two parallel steps."""
    obs1, rew1, term1, trunc1, inf1 = out1
    obs2, rew2, term2, trunc2, inf2 = out2
    assert obs1.keys() == obs2.keys()
    for a in obs1:
        assert obs1[a].dtype == obs2[a].dtype
        np.testing.assert_array_equal(obs1[a], obs2[a])
    assert rew1 == rew2 and term1 == term2 and trunc1 == trunc2
    assert inf1.keys() == inf2.keys()
    for a in inf1:
        assert inf1[a].keys() == inf2[a].keys()
        for k in inf1[a]:
            np.testing.assert_array_equal(inf1[a][k], inf2[a][k], err_msg=f"{a} {k}")


BAD_ACTIONS = [
    pytest.param(
        lambda: {**acts(), "follower_2": np.array([np.nan], np.float32)},
        ValueError,
        r"follower_2.*NaN or inf",
        id="nan",
    ),
    pytest.param(
        lambda: {**acts(), "follower_3": np.array([np.inf], np.float32)},
        ValueError,
        r"follower_3.*NaN or inf",
        id="inf",
    ),
    pytest.param(
        lambda: {**acts(), "follower_1": -np.inf},
        ValueError,
        r"follower_1.*NaN or inf",
        id="-inf-scalar",
    ),
    pytest.param(
        lambda: {a: v for a, v in acts().items() if a != "follower_3"},
        KeyError,
        r"missing.*follower_3",
        id="missing-agent",
    ),
    pytest.param(
        lambda: {**acts(), "follower_9": np.array([0.1], np.float32)},
        KeyError,
        r"unknown.*follower_9",
        id="unknown-agent",
    ),
    pytest.param(
        lambda: {**acts(), "follower_4": np.array([0.1, 0.2], np.float32)},
        ValueError,
        r"follower_4 has shape \(2,\).*expected \(1,\)",
        id="wrong-shape",
    ),
    pytest.param(
        lambda: {**acts(), "follower_4": np.zeros((1, 1), np.float32)},
        ValueError,
        r"follower_4 has shape \(1, 1\)",
        id="wrong-ndim",
    ),
    pytest.param(
        lambda: {**acts(), "follower_1": "fast"},
        TypeError,
        r"follower_1 must be numeric",
        id="non-numeric",
    ),
    pytest.param(
        lambda: {**acts(), "follower_2": None},
        (TypeError, ValueError),  # np.asarray(None, float) is NaN: reported as NaN
        r"follower_2",
        id="none",
    ),
    pytest.param(lambda: [0.1, 0.2, 0.3, 0.4], TypeError, r"dict", id="not-a-dict"),
]


@pytest.mark.parametrize("bad,exc,pattern", BAD_ACTIONS)
@pytest.mark.parametrize("name", ["randomized", "dos"])
def test_parallel_env_rejects_and_is_unchanged(name, bad, exc, pattern):
    env, twin = parallel_env(name), parallel_env(name)
    for e in (env, twin):
        e.reset(seed=123)
        for _ in range(7):
            e.step(acts(0.3))
    before = env.core.snapshot()
    agents_before = list(env.agents)
    with pytest.raises(exc, match=pattern):
        env.step(bad())
    assert env.agents == agents_before
    assert_same_snapshot(env.core.snapshot(), before)
    # the next valid steps are bit-identical to an env that never saw the bad call
    for k in range(3):
        assert_same_step(env.step(acts(-0.1 * k)), twin.step(acts(-0.1 * k)))
    np.testing.assert_array_equal(env.state(), twin.state())
    # and the generators were not touched: an unseeded reset draws the same episode
    o1, i1 = env.reset()
    o2, i2 = twin.reset()
    for a in AGENTS:
        np.testing.assert_array_equal(o1[a], o2[a])
        np.testing.assert_array_equal(i1[a]["state"], i2[a]["state"])


def test_parallel_env_deepcopy_reference():
    env = parallel_env("paper-fault-attack")
    env.reset(seed=0)
    env.step(acts())
    ref = copy.deepcopy(env)
    with pytest.raises(ValueError, match="follower_1"):
        env.step({**acts(), "follower_1": np.array([np.nan])})
    with pytest.raises(KeyError, match="follower_4"):
        env.step({a: v for a, v in acts().items() if a != "follower_4"})
    for _ in range(5):
        assert_same_step(env.step(acts(0.7)), ref.step(acts(0.7)))


def test_parallel_step_before_reset():
    env = parallel_env("paper-nominal")
    with pytest.raises(RuntimeError, match=r"before reset"):
        env.step(acts())
    # still usable afterwards, and identical to a fresh env
    env.reset(seed=5)
    fresh = parallel_env("paper-nominal")
    fresh.reset(seed=5)
    assert_same_step(env.step(acts()), fresh.step(acts()))


def test_parallel_step_after_episode_end():
    env = parallel_env("paper-nominal", x_limit=1.2)
    env.reset(seed=0)
    while env.agents:
        env.step(acts(1.0, env.agents))
    with pytest.raises(RuntimeError, match=r"episode is over.*reset"):
        env.step(acts())


def test_out_of_range_finite_action_is_clipped_not_rejected():
    env = parallel_env("paper-nominal")
    env.reset(seed=0)
    _, _, _, _, infos = env.step({**acts(), "follower_1": np.array([1e30])})
    assert infos["follower_1"]["u_commanded"] == 50.0


# --------------------------------------------------------------------------- Gymnasium
GYM_BAD = [
    pytest.param(np.zeros(3, np.float32), ValueError, r"shape \(3,\).*expected \(4,\)", id="short"),
    pytest.param(np.zeros((2, 4), np.float32), ValueError, r"shape \(2, 4\)", id="2d"),
    pytest.param(
        np.array([0.1, np.nan, 0.0, 0.0], np.float32), ValueError, r"NaN or inf.*\[1\]", id="nan"
    ),
    pytest.param(np.array([0.1, 0.0, 0.0, -np.inf]), ValueError, r"NaN or inf.*\[3\]", id="inf"),
    pytest.param("left", TypeError, r"numeric", id="non-numeric"),
]


@pytest.mark.parametrize("bad,exc,pattern", GYM_BAD)
def test_gym_env_rejects_and_is_unchanged(bad, exc, pattern):
    make = lambda: gymnasium.make("mas_envs/LeaderFollower-v0", scenario="randomized").unwrapped
    env, twin = make(), make()
    good = np.array([0.1, -0.2, 0.3, -0.4], np.float32)
    for e in (env, twin):
        e.reset(seed=9)
        for _ in range(4):
            e.step(good)
    before = env.core.snapshot()
    with pytest.raises(exc, match=pattern):
        env.step(bad)
    assert_same_snapshot(env.core.snapshot(), before)
    for _ in range(3):
        o1, r1, te1, tr1, i1 = env.step(good)
        o2, r2, te2, tr2, i2 = twin.step(good)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
        for k in i1:
            np.testing.assert_array_equal(i1[k], i2[k], err_msg=k)


def test_gym_step_before_reset():
    env = gymnasium.make("mas_envs/LeaderFollower-v0", scenario="paper-nominal").unwrapped
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(4, np.float32))


# --------------------------------------------------------------------------- BatchedCore
def test_batched_core_step_before_reset():
    core = BatchedCore(make_scenario("paper-nominal"), 3)
    with pytest.raises(RuntimeError, match=r"before reset"):
        core.step(np.zeros((3, 4)))
    core.reset(seeds=0)
    res = core.step(np.zeros((3, 4)))
    assert res.state.shape == (3, 4, 2)


def test_batched_core_wrong_shape_is_rejected_without_change():
    core = BatchedCore(make_scenario("randomized"), 2)
    core.reset(seeds=1)
    core.step(np.ones((2, 4)))
    before = core.snapshot()
    with pytest.raises(ValueError):
        core.step(np.zeros((3, 4)))
    assert_same_snapshot(core.snapshot(), before)


def test_batched_core_constructor_and_reset_arguments():
    sc = make_scenario("paper-nominal")
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="n_envs"):
            BatchedCore(sc, bad)
    core = BatchedCore(sc, 2)
    with pytest.raises(ValueError, match=r"3 seeds for 2 envs"):
        core.reset(seeds=[1, 2, 3])


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="render_mode"):
        mas_envs.parallel_env("paper-nominal", render_mode="human")
    with pytest.raises(mas_envs.ScenarioError, match="did you mean 'control_dt'"):
        mas_envs.parallel_env("paper-nominal", contrl_dt=0.1)
    with pytest.raises(ValueError, match="render_mode"):
        mas_envs.LeaderFollowerEnv("paper-nominal", render_mode="human")


# -------------------------------------------------------------- scaling, clipping, action_limit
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
    from mas_envs.integrations.vec_env import MultiAgentVecEnv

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


# --------------------------------------------------------------------------- random bad actions
bad_action = st.one_of(
    st.just(np.nan), st.just(np.inf), st.just(-np.inf),
    st.lists(st.floats(-1, 1), min_size=2, max_size=3).map(np.array),
    st.just(np.array([], np.float32)), st.just("0.5"), st.just(None),
    st.just(np.array([1 + 2j])),
)  # fmt: skip


@FUZZ
@given(value=bad_action, who=st.integers(0, 3))
def test_bad_actions_are_rejected_on_every_view_without_change(value, who):
    env = parallel_env("paper-fault-attack")
    env.reset(seed=0)
    snap = env.core.snapshot()
    acts = {a: np.zeros(1, np.float32) for a in env.agents}
    acts[env.agents[who]] = value
    if isinstance(value, float):  # NaN / inf
        error, why = ValueError, "is NaN or inf"
    elif isinstance(value, np.ndarray) and value.dtype.kind == "f":  # a number of entries != 1
        error, why = ValueError, r"has shape \(\d*,\); expected \(1,\)"
    else:  # a string, None, complex
        error, why = TypeError, "must be numeric"
    with pytest.raises(error, match=rf"^action of follower_{who + 1} {why}"):
        env.step(acts)
    assert_same_snapshot(env.core.snapshot(), snap)

    genv = gymnasium.make(mas_envs.GYM_ID, scenario="paper-fault-attack")
    genv.reset(seed=0)
    core = genv.unwrapped.core
    snap = core.snapshot()
    scalar = isinstance(value, float)
    a = np.zeros(4, np.float32)
    if scalar:
        a[who] = value  # NaN / inf in one follower's entry
    for bad in ((a,) if scalar else ()) + (np.full(5, 0.1, np.float32), value):
        with pytest.raises((ValueError, TypeError)):
            genv.step(bad)
    assert_same_snapshot(core.snapshot(), snap)

    venv = MultiAgentVecEnv("paper-fault-attack", n_envs=2)
    venv.seed(0)
    venv.reset()
    snap = venv.core.snapshot()
    if scalar:
        arr = np.zeros((8, 1), np.float32)
        arr[who] = value
        with pytest.raises((ValueError, TypeError)):
            venv.step_async(arr)
    with pytest.raises((ValueError, TypeError)):
        venv.step_async(np.zeros((7, 1), np.float32))
    assert_same_snapshot(venv.core.snapshot(), snap)
