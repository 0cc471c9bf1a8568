"""The batched core (mas_envs/batched.py). Seeding: same seed -> bit-identical episodes;
different seeds differ; the batched core and the single env agree; unseeded resets continue the
generator. Held steps: ``step_held`` counts the control steps each env took."""

from __future__ import annotations

import numpy as np
import pytest

import mas_envs
from mas_envs import BatchedCore, make_scenario, parallel_env
from tests.conftest import AGENTS

STEPS = 300


def action_seq(seed=0, steps=STEPS):
    return np.random.default_rng(seed).uniform(-1, 1, size=(steps, 4)).astype(np.float32)


def rollout(env, seed, actions, reset=True):
    """Stack obs, rewards and true states of one rollout (the reset obs first)."""
    obs, infos = env.reset(seed=seed) if reset else env.reset()
    o = [np.stack([obs[a] for a in AGENTS])]
    s = [np.stack([infos[a]["state"] for a in AGENTS])]
    r, fresh = [], []
    for act in actions:
        if not env.agents:
            break
        obs, rew, _, _, infos = env.step({a: act[i : i + 1] for i, a in enumerate(AGENTS)})
        o.append(np.stack([obs[a] for a in AGENTS]))
        s.append(np.stack([infos[a]["state"] for a in AGENTS]))
        r.append([rew[a] for a in AGENTS])
        fresh.append([infos[a]["links_blocked"] for a in AGENTS])
    return {
        "obs": np.stack(o),
        "state": np.stack(s),
        "reward": np.array(r),
        "blocked": np.array(fresh),
        "gain": env.core.gain.copy(),
        "bias": env.core.bias.copy(),
        "sensor": env.core.sensor.copy(),
        "dos": env.core.network.intervals.copy(),
    }


def assert_identical(t1, t2):
    for k in t1:
        assert t1[k].shape == t2[k].shape, k
        np.testing.assert_array_equal(t1[k], t2[k], err_msg=k)


@pytest.mark.parametrize("name", ["randomized", "dos"])
def test_same_seed_bit_identical(name):
    acts = action_seq(1)
    t1 = rollout(parallel_env(name), 2024, acts)
    t2 = rollout(parallel_env(name), 2024, acts)
    assert_identical(t1, t2)
    # the same env object re-seeded replays the episode too
    env = parallel_env(name)
    rollout(env, 7, acts[:50])
    assert_identical(rollout(env, 2024, acts), t1)


def test_randomized_seeds_differ_in_init_and_faults():
    acts = action_seq(2, 50)
    t1 = rollout(parallel_env("randomized"), 1, acts)
    t2 = rollout(parallel_env("randomized"), 2, acts)
    assert not np.array_equal(t1["state"][0], t2["state"][0])  # random initial state
    assert not np.array_equal(t1["gain"], t2["gain"])  # random fault draws
    assert not np.array_equal(t1["bias"], t2["bias"])
    assert not np.array_equal(t1["sensor"], t2["sensor"])  # random deception amplitude
    assert np.abs(t1["obs"] - t2["obs"]).max() > 1e-2
    # drawn parameters lie in the documented ranges (gain rows: base, amp, ...)
    for t in (t1, t2):
        base, amp = t["gain"][0, :, 0, 0], t["gain"][0, :, 0, 1]
        assert np.all((0.5 <= base) & (base <= 1.2)) and np.all((0 <= amp) & (amp <= 0.4))
        x0 = t["state"][0]
        assert np.all(np.abs(x0[:, 0]) <= 1.0) and np.all(np.abs(x0[:, 1]) <= 0.5)


def test_dos_seeds_differ_in_schedule():
    acts = action_seq(3)
    t1 = rollout(parallel_env("dos"), 1, acts)
    t2 = rollout(parallel_env("dos"), 2, acts)
    # fixed paper initial state, but a different DoS schedule
    np.testing.assert_array_equal(t1["state"][0], t2["state"][0])
    assert not np.array_equal(t1["dos"], t2["dos"])
    assert not np.array_equal(t1["blocked"], t2["blocked"])
    assert not np.array_equal(t1["obs"], t2["obs"])


def test_unseeded_first_reset_is_random():
    a = rollout(parallel_env("randomized"), None, action_seq(0, 1))
    b = rollout(parallel_env("randomized"), None, action_seq(0, 1))
    assert not np.array_equal(a["state"][0], b["state"][0])


def test_random_init_uses_the_seeded_generator_first():
    """Documented draw order: the initial state is the first draw of default_rng(seed)."""
    sc = make_scenario("randomized")
    env = parallel_env(sc)
    _, infos = env.reset(seed=77)
    want = np.random.default_rng(77).uniform([-1.0, -0.5], [1.0, 0.5], size=(4, 2))
    np.testing.assert_array_equal(np.stack([infos[a]["state"] for a in AGENTS]), want)


@pytest.mark.parametrize("name", ["randomized", "dos"])
def test_batched_core_env_matches_parallel_env(name):
    sc = make_scenario(name)
    seeds = [10, 11, 12]
    core = BatchedCore(sc, len(seeds))
    obs0 = core.reset(seeds=seeds)
    acts = [action_seq(s, 200) for s in seeds]  # a different action sequence per env
    singles = [parallel_env(sc) for _ in seeds]
    single_obs = [env.reset(seed=s)[0] for env, s in zip(singles, seeds)]
    for e in range(len(seeds)):
        np.testing.assert_array_equal(obs0[e], np.stack([single_obs[e][a] for a in AGENTS]))
    for k in range(200):
        # same arithmetic as the env facade: float32 action -> float64, × u_max
        u = np.stack([acts[e][k].astype(np.float64) * sc.u_max for e in range(len(seeds))])
        res = core.step(u)
        for e, env in enumerate(singles):
            obs, rew, term, trunc, infos = env.step(
                {a: acts[e][k][i : i + 1] for i, a in enumerate(AGENTS)}
            )
            np.testing.assert_array_equal(res.obs[e], np.stack([obs[a] for a in AGENTS]))
            np.testing.assert_array_equal(res.reward[e], [rew[a] for a in AGENTS])
            np.testing.assert_array_equal(
                res.state[e], np.stack([infos[a]["state"] for a in AGENTS])
            )
            assert bool(res.terminated[e]) == term[AGENTS[0]]
            assert bool(res.truncated[e]) == trunc[AGENTS[0]]


def test_batched_core_int_seed_convention_and_partial_reset():
    """An int seed s gives env e the seed s + e; a masked reset leaves the other envs alone."""
    sc = make_scenario("randomized")
    core = BatchedCore(sc, 4)
    obs = core.reset(seeds=100)
    ref = BatchedCore(sc, 4)
    np.testing.assert_array_equal(obs, ref.reset(seeds=[100, 101, 102, 103]))
    env = parallel_env(sc)
    o, _ = env.reset(seed=102)
    np.testing.assert_array_equal(obs[2], np.stack([o[a] for a in AGENTS]))

    u = np.full((4, 4), 5.0)
    for _ in range(10):
        core.step(u)
    x_before = core.x.copy()
    mask = np.array([False, True, False, False])
    core.reset(seeds=[555], mask=mask)
    np.testing.assert_array_equal(core.x[[0, 2, 3]], x_before[[0, 2, 3]])
    np.testing.assert_array_equal(core.steps, [10, 0, 10, 10])
    single = BatchedCore(sc, 1)
    single.reset(seeds=[555])
    np.testing.assert_array_equal(core.x[1], single.x[0])
    np.testing.assert_array_equal(core.gain[1], single.gain[0])


@pytest.mark.parametrize("name", ["randomized", "dos"])
def test_unseeded_reset_continues_the_generator(name):
    acts = action_seq(4, 100)

    def sequence():
        env = parallel_env(name)
        first = rollout(env, 31, acts)
        second = rollout(env, None, acts, reset=False)
        third = rollout(env, None, acts, reset=False)
        return first, second, third

    a, b = sequence(), sequence()
    for ta, tb in zip(a, b):
        assert_identical(ta, tb)
    first, second, third = a
    # continuing (not re-seeding with the same seed): each episode draws anew
    drawn = "dos" if name == "dos" else "gain"
    assert not np.array_equal(first[drawn], second[drawn])
    assert not np.array_equal(second["obs"], third["obs"])
    if name == "randomized":
        assert not np.array_equal(first["state"][0], second["state"][0])
    # and differs from a fresh episode with the same seed
    fresh = rollout(parallel_env(name), 31, acts)
    assert_identical(fresh, first)
    assert not np.array_equal(fresh["obs"], second["obs"])


@pytest.mark.slow
def test_parallel_kernel_build_matches_serial():
    """Two blocks or more run the threaded kernel (envs vectorised in blocks); an env at the
    start, inside, at the edge of a block or in the partial last block equals its own E = 1 run
    bit for bit."""
    from mas_envs.core import kernel

    sc = make_scenario("randomized")
    n = 2 * kernel.BLOCK + 3
    seeds = list(range(500, 500 + n))
    big = BatchedCore(sc, n)
    big.reset(seeds=seeds)
    picked = [0, 1, 7, kernel.BLOCK - 1, kernel.BLOCK, 2 * kernel.BLOCK, n - 1]
    smalls = {e: BatchedCore(sc, 1) for e in picked}
    for e, c in smalls.items():
        c.reset(seeds=[seeds[e]])
    u = np.random.default_rng(0).uniform(-50, 50, size=(30, n, 4))
    for k in range(30):
        res = big.step(u[k])
        for e, c in smalls.items():
            r1 = c.step(u[k, e : e + 1])
            np.testing.assert_array_equal(res.state[e], r1.state[0])
            np.testing.assert_array_equal(res.obs[e], r1.obs[0])


# ----------------------------------------------------------------------------------- held steps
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
