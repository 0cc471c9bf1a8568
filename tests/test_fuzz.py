"""Property-based tests (hypothesis): every valid random scenario simulates with finite
observations until the divergence flag; every invalid one raises the config error
(``ScenarioError``), never a crash from inside numpy or numba; random bad actions are rejected
on every view with the env left unchanged. Plus long runs: envs are freed, memory stays flat."""

from __future__ import annotations

import gc
import math
import weakref

import gymnasium
import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import mas_envs  # noqa: E402
from mas_envs import ScenarioError, make_scenario, parallel_env  # noqa: E402
from mas_envs.envs.vec_env import MultiAgentVecEnv  # noqa: E402
from tests.helpers import assert_same_snapshot  # noqa: E402

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

finite = st.floats(-1e3, 1e3, allow_nan=False)


@st.composite
def scenario_data(draw) -> dict:
    """A valid scenario as the plain mapping a YAML file would hold."""
    n = draw(st.integers(1, 5))
    dt = draw(st.sampled_from([0.005, 0.01, 0.02]))
    sub = draw(st.sampled_from([1, 2, 5]))
    agents = st.lists(st.integers(1, n), max_size=n, unique=True)
    window = {"onset": draw(st.floats(0.0, 0.3)), "agents": draw(agents)}
    gain = draw(st.sampled_from([
        [],
        [{"kind": "loss", "value": draw(st.floats(0.05, 1.0)), **window}],
        [{"kind": "sinusoidal", "amplitude": draw(st.floats(0.0, 0.5))}],
        [{"kind": "stuck", "agents": [1]}],
    ]))  # fmt: skip
    bias = draw(st.sampled_from([[], [{"kind": "constant", "value": draw(st.floats(-2, 2))}]]))
    sensor = draw(st.sampled_from([
        [], [{"kind": "multiplicative", "amplitude": draw(st.floats(0.0, 0.5))}],
        [{"kind": "additive", "amplitude": draw(st.floats(0.0, 0.5))}],
    ]))  # fmt: skip
    gain_d = draw(st.floats(0.2, 2.0)) * draw(st.sampled_from([-1.0, 1.0]))
    channel = draw(st.sampled_from([[], [{"kind": "gain", "gain": gain_d}],
                                    [{"kind": "injection", "amplitude": draw(st.floats(0, 2))}]]))  # fmt: skip
    mode = "global" if n == 1 else draw(st.sampled_from(["global", "graph"]))
    data = {
        "n_agents": n,
        "control_dt": dt,
        "sim_dt": dt / sub,
        "duration": dt * draw(st.integers(5, 40)),
        "integrator": draw(st.sampled_from(["rk4", "euler"])),
        "u_max": draw(st.floats(1.0, 100.0)),
        "random_init": True,
        "graph": {"mode": mode},
        "faults": {"gain": gain, "bias": bias},
        "attacks": {"sensor": sensor, "channel": channel,
                    "dos": draw(st.sampled_from([None, {"duty_cycle": draw(st.floats(0.05, 0.6)),
                                                        "mean_duration": 0.05}]))},
        "reward": {"error_cap": draw(st.floats(0.1, 10.0)), "team_weight": draw(st.floats(0, 1))},
    }  # fmt: skip
    return data


@FUZZ
@given(data=scenario_data(), seed=st.integers(0, 2**31 - 1), k=st.integers(1, 4))
def test_every_valid_scenario_gives_finite_observations(data, seed, k):
    sc = mas_envs.Scenario.from_dict(data)
    env = parallel_env(sc, decision_interval=k)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    while env.agents:
        for o in obs.values():
            assert np.all(np.isfinite(o))
        act = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(act)
        assert all(math.isfinite(r) for r in rew.values())
    for o in obs.values():  # the last observation too, diverged or not
        assert np.all(np.isfinite(o))


BAD_VALUES = [
    ("n_agents", 0), ("n_agents", 2.5), ("n_agents", "four"), ("control_dt", -0.01),
    ("control_dt", float("nan")), ("sim_dt", 0.003), ("duration", 0.015), ("u_max", 0.0),
    ("u_max", [50]), ("x_limit", float("inf")), ("integrator", "rk45"), ("random_init", "yes"),
    ("colour", "red"), ("graph", {"mode": "mesh"}), ("graph", {"adjacency": [[0, 1]]}),
    ("faults", {"gain": [{"kind": "loss", "value": -0.5}]}),
    ("faults", {"gain": [{"kind": "los", "value": 0.5}]}),
    ("faults", {"gain": [{"kind": "loss", "value": 0.5, "agents": [9]}]}),
    ("faults", {"gain": [{"kind": "loss", "onset": 5.0, "end": 1.0}]}),
    ("faults", {"bias": [{"kind": "constant", "value": "big"}]}),
    ("attacks", {"channel": [{"kind": "gain", "gain": 0.0}]}),
    ("attacks", {"dos": {"duty_cycle": 1.5}}), ("attacks", {"sensor": "all"}),
    ("reward", {"error_cap": -1.0}), ("reward", {"team_weight": 2.0}),
    ("initial_state", {"values": [[0.1, 0.2]]}),
]  # fmt: skip


@pytest.mark.parametrize(("key", "value"), BAD_VALUES)
def test_every_invalid_field_raises_the_config_error(key, value):
    data = make_scenario("paper-fault-attack").to_dict()
    data[key] = value
    with pytest.raises(ScenarioError):
        mas_envs.Scenario.from_dict(data)


@FUZZ
@given(data=scenario_data(), key=st.sampled_from([k for k, _ in BAD_VALUES]),
       junk=st.one_of(st.text(max_size=3), st.none(), st.lists(finite, max_size=2),
                      st.floats(allow_nan=True), st.integers(-5, 0)))  # fmt: skip
def test_random_junk_in_any_field_raises_only_the_config_error(data, key, junk):
    data[key] = junk
    try:
        sc = mas_envs.Scenario.from_dict(data)
    except ScenarioError:
        return  # the expected outcome for junk
    # some junk is valid (e.g. an empty list of faults): then it must simulate
    env = parallel_env(sc)
    obs, _ = env.reset(seed=0)
    assert all(np.all(np.isfinite(o)) for o in obs.values())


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


# ------------------------------------------------------------------------------ long runs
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
