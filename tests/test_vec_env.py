"""The native SB3 VecEnv (:class:`mas_envs.integrations.vec_env.MultiAgentVecEnv`) against SB3's VecEnv
contract, the batched core and the ParallelEnv; SB3 wrappers, callbacks and algorithms on it;
copies out, an ending env inside a held step, and the SuperSuit path (with its documented
defects)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.callbacks import EvalCallback  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize  # noqa: E402
from stable_baselines3.common.vec_env.util import obs_space_info  # noqa: E402

from mas_envs import BatchedCore, make_scenario, parallel_env  # noqa: E402
from mas_envs.integrations.vec_env import MultiAgentVecEnv  # noqa: E402
from tests.conftest import SLOTS, D, E, N  # noqa: E402
from tests.helpers import assert_same_snapshot  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")
SHORT = {"control_dt": 0.1}  # 20 s episodes of 200 control steps


def small_actions(steps, seed=0, scale=0.05, slots=SLOTS):
    """Actions that keep the plant well inside its box (no divergence) for a whole episode."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-scale, scale, size=(steps, slots, 1)).astype(np.float32)


# ------------------------------------------------------------------------------ the contract
def test_spaces_reset_and_step_follow_the_vecenv_contract():
    venv = MultiAgentVecEnv("paper-fault-attack", n_envs=E)
    assert isinstance(venv, VecEnv)
    assert venv.num_envs == SLOTS
    keys, shapes, dtypes = obs_space_info(venv.observation_space)
    assert keys == [None] and shapes[None] == (D,) and dtypes[None] == np.float32
    assert venv.action_space.shape == (1,) and venv.action_space.dtype == np.float32
    assert venv.render_mode is None
    obs = venv.reset()
    assert obs.shape == (SLOTS, D) and obs.dtype == np.float32
    assert all(venv.observation_space.contains(o) for o in obs)
    assert len(venv.reset_infos) == SLOTS
    out = venv.step(np.zeros((SLOTS, 1), np.float32))
    assert len(out) == 4
    obs, rewards, dones, infos = out
    assert obs.shape == (SLOTS, D) and obs.dtype == np.float32
    assert rewards.shape == (SLOTS,) and np.issubdtype(rewards.dtype, np.floating)
    assert dones.shape == (SLOTS,) and dones.dtype == bool and not dones.any()
    assert isinstance(infos, list) and len(infos) == SLOTS
    assert all(isinstance(i, dict) for i in infos)
    # slot e·N + i is follower i+1 of env e: the batched core's obs, flattened env-major
    ref = BatchedCore(venv.scenario, E)
    ref.reset(seeds=[0, 1])
    venv.seed(0)
    venv.reset()
    res = ref.step(np.arange(SLOTS).reshape(E, N) / SLOTS * venv.scenario.u_max)
    obs, *_ = venv.step((np.arange(SLOTS) / SLOTS).astype(np.float32)[:, None])
    np.testing.assert_array_equal(obs.reshape(E, N, D), res.obs)
    # the attribute API SB3 wrappers use answers one value per slot
    assert venv.get_attr("n_agents") == [N] * SLOTS
    assert venv.get_attr("n_agents", indices=[0, 3]) == [N, N]
    assert venv.env_is_wrapped(VecMonitor) == [False] * SLOTS
    assert len(venv.env_method("seed", indices=0)) == 1
    with pytest.raises(RuntimeError, match="step_async"):
        MultiAgentVecEnv("paper-fault-attack", n_envs=1).step_wait()


@pytest.mark.parametrize("scenario", ["paper-fault-attack", "randomized"])
def test_time_limit_marks_every_slot_truncated_with_terminal_observation(scenario):
    venv = MultiAgentVecEnv(scenario, n_envs=E, **SHORT)
    sc = venv.scenario
    assert sc.max_steps == 200
    ref = BatchedCore(sc, E)  # the same envs stepped in parallel
    venv.seed(11)
    np.testing.assert_array_equal(venv.reset(), ref.reset(seeds=[11, 12]).reshape(SLOTS, D))
    acts = small_actions(2 * sc.max_steps + 1, seed=3)
    for k, a in enumerate(acts):
        obs, rewards, dones, infos = venv.step(a)
        res = ref.step(a.reshape(E, N).astype(np.float64) * sc.u_max)
        np.testing.assert_array_equal(rewards, res.reward.reshape(-1).astype(np.float32))
        if (k + 1) % sc.max_steps:
            assert not dones.any(), k
            assert not res.truncated.any() and not res.terminated.any()
            assert all(i == {} for i in infos)
            np.testing.assert_array_equal(obs, res.obs.reshape(SLOTS, D), err_msg=str(k))
            continue
        assert res.truncated.all() and not res.diverged.any()
        assert dones.all(), k  # every slot of every env ends on the time limit
        for slot in range(SLOTS):
            e, i = divmod(slot, N)
            assert infos[slot]["TimeLimit.truncated"] is True
            assert infos[slot]["diverged"] is False
            np.testing.assert_array_equal(infos[slot]["terminal_observation"], res.obs[e, i])
            assert infos[slot]["tracking_error"] == pytest.approx(res.tracking_error[e, i])
        # the returned observation is the reset one (unseeded resets continue the generators)
        new = ref.reset(mask=np.ones(E, bool))
        np.testing.assert_array_equal(obs, new.reshape(SLOTS, D))
        assert np.all(obs[:, 0] == 0.0)  # time field back to 0
        assert not np.array_equal(obs, res.obs.reshape(SLOTS, D))


def test_divergence_is_not_a_truncation_and_ends_only_that_env():
    venv = MultiAgentVecEnv("paper-fault-attack", n_envs=E, x_limit=1.2)
    ref = BatchedCore(venv.scenario, E)
    venv.seed(0)
    venv.reset()
    ref.reset(seeds=[0, 1])
    a = np.zeros((E, N), np.float32)
    a[0] = 1.0  # env 0 pushed out of its ±1.2 box; env 1 left alone
    for k in range(50):  # noqa: B007 - k is read after the loop
        obs, rewards, dones, infos = venv.step(a.reshape(SLOTS, 1))
        res = ref.step(a.astype(np.float64) * venv.scenario.u_max)
        if dones.any():
            break
    else:
        pytest.fail("env 0 never diverged")
    assert res.diverged[0] and not res.diverged[1] and k < 10
    np.testing.assert_array_equal(dones, [True] * N + [False] * N)
    for i in range(N):
        assert infos[i]["TimeLimit.truncated"] is False
        assert infos[i]["diverged"] is True
        np.testing.assert_array_equal(infos[i]["terminal_observation"], res.obs[0, i])
    assert all(info == {} for info in infos[N:])
    np.testing.assert_allclose(rewards, res.reward.reshape(-1).astype(np.float32))
    assert np.all(rewards[:N] <= -venv.scenario.reward.divergence_penalty)
    # env 0 restarted, env 1 carries on
    assert np.all(obs[:N, 0] == 0.0)
    np.testing.assert_array_equal(obs[N:], res.obs[1])


# ------------------------------------------------------------------------------ seeding
def _first_rollout(venv, seed, acts):
    venv.seed(seed)
    out = [venv.reset()]
    rewards = []
    for a in acts:
        obs, r, _, _ = venv.step(a)
        out.append(obs)
        rewards.append(r)
    return np.stack(out), np.stack(rewards)


def test_seed_then_reset_replays_and_env_e_is_parallel_env_seeded_s_plus_e():
    venv = MultiAgentVecEnv("randomized", n_envs=E)
    acts = small_actions(40, seed=5, scale=0.5)
    assert venv.seed(100) == [100] * N + [101] * N  # one seed per slot: env e gets 100 + e
    o1, r1 = _first_rollout(venv, 100, acts)
    o2, r2 = _first_rollout(venv, 100, acts)  # same object, re-seeded
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    o3, _ = _first_rollout(MultiAgentVecEnv("randomized", n_envs=E), 100, acts)  # fresh object
    np.testing.assert_array_equal(o1, o3)
    agents = [f"follower_{i}" for i in range(1, N + 1)]
    for e in range(E):
        env = parallel_env("randomized")
        obs, _ = env.reset(seed=100 + e)
        np.testing.assert_array_equal(
            o1[0, e * N : (e + 1) * N], np.stack([obs[ag] for ag in agents])
        )
        for k, a in enumerate(acts):
            obs, rew, _, _, _ = env.step({ag: a[e * N + i] for i, ag in enumerate(agents)})
            np.testing.assert_array_equal(
                o1[k + 1, e * N : (e + 1) * N], np.stack([obs[ag] for ag in agents])
            )
            np.testing.assert_allclose(
                r1[k, e * N : (e + 1) * N], [rew[ag] for ag in agents], rtol=1e-6
            )
    # different seeds differ (random initial states and fault parameters)
    o4, _ = _first_rollout(venv, 101, acts)
    assert not np.array_equal(o1[0], o4[0])
    # env 1 under seed 100 starts where env 0 under seed 101 does
    np.testing.assert_array_equal(o1[0, N:], o4[0, :N])
    # an unseeded reset continues the generators: a new episode, not a replay
    assert not np.array_equal(venv.reset(), o4[0])


# ------------------------------------------------------------------------------ SB3 wrappers
def test_vec_monitor_reports_episodes_of_length_200():
    venv = VecMonitor(MultiAgentVecEnv("paper-fault-attack", n_envs=E, **SHORT))
    venv.seed(0)
    venv.reset()
    ret = np.zeros(SLOTS)
    for k, a in enumerate(small_actions(200)):
        _, r, dones, infos = venv.step(a)
        ret += r
        if k < 199:
            assert not any("episode" in i for i in infos)
    assert dones.all()
    for slot, info in enumerate(infos):
        assert info["episode"]["l"] == 200
        assert info["episode"]["r"] == pytest.approx(ret[slot], rel=1e-4)
        assert info["TimeLimit.truncated"] is True


@pytest.mark.slow
def test_vec_normalize_training_updates_statistics():
    base = MultiAgentVecEnv("randomized", n_envs=E)
    venv = VecNormalize(base, norm_obs=True, norm_reward=True, gamma=0.99)
    assert venv.training
    venv.seed(0)
    venv.reset()
    count0 = venv.obs_rms.count
    for a in small_actions(60, scale=0.5):
        obs, r, _, _ = venv.step(a)
    assert venv.obs_rms.count == pytest.approx(count0 + 60 * SLOTS)
    assert np.any(venv.obs_rms.mean != 0.0) and np.any(venv.obs_rms.var != 1.0)
    assert venv.ret_rms.count > 1
    raw = venv.get_original_obs()
    expect = np.clip(
        (raw - venv.obs_rms.mean) / np.sqrt(venv.obs_rms.var + venv.epsilon),
        -venv.clip_obs,
        venv.clip_obs,
    )
    np.testing.assert_allclose(obs, expect, rtol=1e-5, atol=1e-5)
    assert not np.allclose(venv.get_original_reward(), r)  # rewards are scaled


@pytest.mark.slow
def test_eval_callback_during_ppo_learn(tmp_path):
    train_env = VecMonitor(MultiAgentVecEnv("paper-fault-attack", n_envs=E, **SHORT))
    eval_env = VecMonitor(MultiAgentVecEnv("paper-fault-attack", n_envs=E, **SHORT))
    cb = EvalCallback(
        eval_env,
        n_eval_episodes=SLOTS,
        log_path=str(tmp_path),
        eval_freq=32,
        deterministic=True,
        verbose=0,
        warn=True,
    )
    model = PPO("MlpPolicy", train_env, n_steps=32, batch_size=64, n_epochs=1, seed=0, verbose=0)
    model.learn(512, callback=cb)
    assert model.num_timesteps == 512
    assert list(cb.evaluations_timesteps) == [256, 512]
    lengths = np.asarray(cb.evaluations_length)
    assert lengths.shape == (2, SLOTS) and np.all(lengths == 200)
    assert np.all(np.isfinite(cb.evaluations_results)) and np.isfinite(cb.last_mean_reward)
    with np.load(tmp_path / "evaluations.npz") as z:
        np.testing.assert_array_equal(z["timesteps"], [256, 512])
        np.testing.assert_array_equal(z["results"], cb.evaluations_results)


@pytest.mark.slow
def test_ppo_learns_on_the_native_vecenv():
    venv = MultiAgentVecEnv("randomized", n_envs=E)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=2, seed=0, verbose=0)
    model.learn(512)
    assert model.num_timesteps == 512
    actions, _ = model.predict(venv.reset(), deterministic=True)
    assert actions.shape == (SLOTS, 1)


@pytest.mark.slow
def test_sac_learns_on_the_native_vecenv():
    venv = VecNormalize(MultiAgentVecEnv("randomized", n_envs=E))
    model = SAC("MlpPolicy", venv, learning_starts=64, batch_size=64, buffer_size=5_000, train_freq=1,
                gradient_steps=1, policy_kwargs={"net_arch": [64, 64]}, seed=0, verbose=0)  # fmt: skip
    model.learn(320)
    assert model.num_timesteps == 320
    assert model.replay_buffer.size() == 320 // SLOTS
    assert model._n_updates > 0


# ------------------------------------------------------------------------------ bad actions
@pytest.mark.parametrize(
    ("bad", "match"),
    [
        pytest.param(np.full((SLOTS, 1), np.nan, np.float32), "NaN or inf", id="nan"),
        pytest.param(
            np.where(np.arange(SLOTS)[:, None] == 5, np.inf, 0.0), "NaN or inf", id="inf-one-slot"
        ),
        pytest.param(np.zeros((SLOTS, 2), np.float32), "shape", id="two-per-slot"),
        pytest.param(np.zeros((SLOTS - 1, 1), np.float32), "shape", id="one-slot-missing"),
        pytest.param(np.zeros(SLOTS + N, np.float32), "shape", id="one-env-too-many"),
    ],
)
def test_bad_actions_raise_and_leave_the_env_unchanged(bad, match):
    venv = MultiAgentVecEnv("randomized", n_envs=E)
    venv.seed(4)
    venv.reset()
    acts = small_actions(5, scale=0.5)
    for a in acts[:3]:
        venv.step(a)
    snap = venv.core.snapshot()
    with pytest.raises(ValueError, match=match):
        venv.step(bad)
    assert_same_snapshot(snap, venv.core.snapshot())
    # and the next good step is the one an untouched env takes
    twin = MultiAgentVecEnv("randomized", n_envs=E)
    twin.seed(4)
    twin.reset()
    for a in acts[:3]:
        twin.step(a)
    for a in acts[3:]:
        out, twin_out = venv.step(a), twin.step(a)
        np.testing.assert_array_equal(out[0], twin_out[0])
        np.testing.assert_array_equal(out[1], twin_out[1])


# ------------------------------------------------------------------------------ SuperSuit
def _supersuit_venv(n_copies=1, **overrides):
    ss = pytest.importorskip("supersuit")
    markov = ss.pettingzoo_env_to_vec_env_v1(parallel_env("paper-fault-attack", **overrides))
    return ss.concat_vec_envs_v1(
        markov, num_vec_envs=n_copies, num_cpus=0, base_class="stable_baselines3"
    )


def test_supersuit_path_steps_and_documents_its_defects():
    """SuperSuit 3.11 + SB3 2.x: stepping works, but (1) ``seed()`` raises because SuperSuit's
    ``ConcatVecEnv`` has no ``seed`` method (so ``PPO(..., seed=k)`` fails too); the workaround
    is ``venv.venv.reset(seed=k)``, after which SB3's unseeded resets continue the seeded
    generators; (2) at the time limit the infos carry ``terminal_observation`` but no
    ``TimeLimit.truncated`` (SB3 then treats truncation as termination and does not bootstrap),
    and the terminal step's info fields are overwritten by the reset infos."""
    venv = _supersuit_venv(**SHORT)
    assert venv.num_envs == N
    with pytest.raises(AttributeError, match="seed"):
        venv.seed(0)
    with pytest.raises(AttributeError, match="seed"):
        PPO("MlpPolicy", venv, n_steps=64, batch_size=64, seed=0)
    obs, _ = venv.venv.reset(seed=3)  # the workaround: seed the underlying gymnasium VectorEnv
    env = parallel_env("paper-fault-attack", **SHORT)
    ref_obs, _ = env.reset(seed=3)
    agents = list(env.possible_agents)
    np.testing.assert_array_equal(obs, np.stack([ref_obs[a] for a in agents]))
    acts = small_actions(200, slots=N)
    for k, a in enumerate(acts):
        obs, rewards, dones, infos = venv.step(a)
        ref_obs, ref_rew, _, ref_trunc, ref_infos = env.step(
            {ag: a[i] for i, ag in enumerate(agents)}
        )
        np.testing.assert_allclose(rewards, [ref_rew[ag] for ag in agents], rtol=1e-6)
        if k < 199:
            assert not np.any(dones)
            np.testing.assert_array_equal(obs, np.stack([ref_obs[ag] for ag in agents]))
    assert all(ref_trunc.values()) and np.all(dones)
    for i, ag in enumerate(agents):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], ref_obs[ag])
        assert "TimeLimit.truncated" not in infos[i]  # defect (2)
        assert infos[i]["time"] == 0.0 != ref_infos[ag]["time"]  # reset info wins
    assert np.all(obs[:, 0] == 0.0)  # auto-reset


@pytest.mark.slow
def test_ppo_learns_on_the_supersuit_path():
    venv = _supersuit_venv()
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, verbose=0)
    model.learn(256)
    assert model.num_timesteps == 256


# ----------------------------------------------------------------------------------- copies out
def test_the_sb3_vec_view_hands_out_copies():
    from mas_envs.integrations.vec_env import MultiAgentVecEnv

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


# ---------------------------------------------------------------------------- decision interval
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
