"""The batched clients: Gymnasium's vector entry point, the native TorchRL env, BenchMARL's
algorithms on the mas-envs task family, and the lean-info PettingZoo view under TorchRL's
``PettingZooWrapper``. The vector env needs only Gymnasium (it runs in the default suite);
the rest needs the ``clients`` extra and BenchMARL (CI's second environment, README)."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

import mas_envs
from tests.conftest import ROOT
from tests.helpers import needs

sys.path.insert(0, str(ROOT))  # the examples/ folder as a package


# ------------------------------------------------------------------------------ Gymnasium vector
def _vec(mode: str, n: int, **kw):
    return gym.make_vec(mas_envs.GYM_ID, num_envs=n, vectorization_mode=mode, **kw)


def test_make_vec_vector_entry_point_is_a_vector_env_over_one_core():
    from mas_envs.envs.vector import LeaderFollowerVectorEnv

    envs = _vec("vector_entry_point", 5, scenario="severe-fault", decision_interval=10)
    single = gym.make(mas_envs.GYM_ID, scenario="severe-fault")
    assert isinstance(envs, gym.vector.VectorEnv) and isinstance(envs, LeaderFollowerVectorEnv)
    assert envs.num_envs == 5 and envs.core.n_envs == 5
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space == gym.vector.utils.batch_space(single.observation_space, 5)
    assert envs.action_space == gym.vector.utils.batch_space(single.action_space, 5)
    assert envs.metadata["autoreset_mode"].value == "NextStep"
    obs, info = envs.reset(seed=0)
    assert obs.shape == (5, 32) and obs.dtype == np.float32 and obs in envs.observation_space
    assert info["state"].shape == (5, 4, 2) and info["_state"].all()
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert obs in envs.observation_space
    assert rew.shape == term.shape == trunc.shape == (5,) and rew.dtype == np.float64
    assert term.dtype == trunc.dtype == np.bool_
    assert envs.spec.kwargs["vectorization_mode"] == "vector_entry_point"


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_entry_point_returns_what_sync_mode_returns(mode):
    """Same seeds and actions: the same observations, rewards, flags and infos as Gymnasium's
    SyncVectorEnv of the single env, through divergences (terminated), time limits inside a
    held action (truncated), Gymnasium's autoreset and a masked reset."""
    kw = dict(scenario="randomized", decision_interval=7, duration=0.5)
    fast = _vec("vector_entry_point", 6, autoreset_mode=mode, **kw)
    sync = _vec("sync", 6, vector_kwargs={"autoreset_mode": mode}, **kw)
    seeds = [11, 12, 13, 14, 15, 16]
    for a, b in zip(fast.reset(seed=seeds), sync.reset(seed=seeds)):
        _same(a, b)
    rng = np.random.default_rng(0)
    ended = {"terminated": 0, "truncated": 0}
    for _t in range(40):
        action = rng.uniform(-0.05, 0.05, (6, 4)).astype(np.float32)
        action[:2] = 1.0  # full thrust: envs 0 and 1 diverge before the time limit
        got, want = fast.step(action), sync.step(action)
        for x, y in zip(got, want):
            _same(x, y)
        ended["terminated"] += int(got[2].sum())
        ended["truncated"] += int(got[3].sum())
    assert ended["terminated"] > 0 and ended["truncated"] > 0, ended  # both kinds of end
    mask = np.array([True, False] * 3)
    _same(fast.reset(seed=[5] * 6, options={"reset_mask": mask}),
          sync.reset(seed=[5] * 6, options={"reset_mask": mask}))  # fmt: skip


def _same(a, b) -> None:
    if isinstance(b, (tuple, list)) and not isinstance(b, np.ndarray):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(b, dict):
        assert set(a) == set(b), set(a) ^ set(b)
        for k in b:
            _same(a[k], b[k])
    elif isinstance(b, np.ndarray) and b.dtype == object:
        assert a.shape == b.shape
        for x, y in zip(a, b):
            assert (x is None) == (y is None)
            if y is not None:
                _same(x, y)
    else:
        np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-6)


def test_vector_env_seeding_and_bad_actions():
    a, b = _vec("vector_entry_point", 3), _vec("vector_entry_point", 3)
    oa, _ = a.reset(seed=[4, 5, None])
    ob, _ = b.reset(seed=4)  # env e gets 4 + e
    np.testing.assert_array_equal(oa[:2], ob[:2])
    single, _ = gym.make(mas_envs.GYM_ID).reset(seed=5)
    np.testing.assert_array_equal(ob[1], single)
    before = a.core.snapshot()
    bad = np.zeros((3, 4), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        a.step(bad)
    with pytest.raises(ValueError, match="shape"):
        a.step(np.zeros((2, 4), np.float32))
    np.testing.assert_array_equal(a.core.snapshot()["x"], before["x"])


# ------------------------------------------------------------------------------ TorchRL native
@pytest.mark.parametrize("preset", mas_envs.list_scenarios())
def test_torchrl_env_passes_check_env_specs(preset):
    needs("torchrl", "tensordict")
    from torchrl.envs.utils import check_env_specs

    env = mas_envs.torchrl_env(preset, n_envs=4, decision_interval=10)
    check_env_specs(env, seed=0)
    n, d = env.n_agents, env.core.obs_dim
    assert env.batch_size == (4,)
    assert env.observation_spec["followers", "observation"].shape == (4, n, d)
    assert env.full_action_spec["followers", "action"].shape == (4, n, 1)
    assert env.full_reward_spec["followers", "reward"].shape == (4, n, 1)
    assert env.full_done_spec["done"].shape == env.full_done_spec["truncated"].shape == (4, 1)
    assert env.observation_spec["state"].shape == (
        4,
        n * env.scenario.order + env.scenario.order + 2,
    )


def test_torchrl_env_seeds_each_env_like_a_single_env():
    needs("torchrl", "tensordict")
    env = mas_envs.torchrl_env("randomized", n_envs=3, decision_interval=5)
    env.set_seed(7)
    td = env.reset()
    for e in range(3):
        par = mas_envs.parallel_env("randomized", decision_interval=5)
        obs, _ = par.reset(seed=7 + e)
        np.testing.assert_array_equal(td["followers", "observation"][e].numpy(),
                                      np.stack([obs[a] for a in par.possible_agents]))  # fmt: skip
        np.testing.assert_allclose(td["state"][e].numpy(), par.state(), rtol=1e-6)
    import torch

    action = torch.full((3, 4, 1), 0.1)
    first = env.step(td.set(("followers", "action"), action))["next"]
    env.set_seed(7)
    again = env.step(env.reset().set(("followers", "action"), action))["next"]
    assert (first == again).all()
    par = mas_envs.parallel_env("randomized", decision_interval=5)
    par.reset(seed=7)
    _, rew, *_ = par.step({a: np.array([0.1], np.float32) for a in par.possible_agents})
    np.testing.assert_allclose(first["followers", "reward"][0, :, 0].numpy(),
                               [rew[a] for a in par.possible_agents], rtol=1e-5)  # fmt: skip


def test_torchrl_env_auto_resets_only_the_envs_that_ended():
    needs("torchrl", "tensordict")
    import torch
    from tensordict import TensorDict

    env = mas_envs.torchrl_env("paper-fault-attack", n_envs=4, decision_interval=10, duration=0.3)
    env.set_seed(0)
    td = env.rollout(8, break_when_any_done=False)  # 3 decisions per episode
    done = td["next", "done"][..., 0]
    assert done[:, 2].all() and done[:, 5].all() and not done[:, [0, 1, 3, 4]].any()
    t = env.observation_layout["time"].start
    np.testing.assert_allclose(td["followers", "observation"][:, 3, 0, t].numpy(), 0.0)  # reset
    np.testing.assert_allclose(td["next", "followers", "observation"][:, 2, 0, t].numpy(), 0.3,
                               rtol=1e-6)  # fmt: skip
    # a masked reset restarts env 1 only
    env.reset()
    env.step(env.reset().set(("followers", "action"), torch.zeros(4, 4, 1)))
    before = env.core.x.copy()
    out = env.reset(TensorDict({"_reset": torch.tensor([[False], [True], [False], [False]])}, [4]))
    assert (env.core.steps == [10, 0, 10, 10]).all()
    np.testing.assert_array_equal(env.core.x[[0, 2, 3]], before[[0, 2, 3]])
    assert out["followers", "observation"][1, 0, t] == 0.0
    with pytest.raises(ValueError, match="NaN"):
        env.step(out.set(("followers", "action"), torch.full((4, 4, 1), float("nan"))))


# ------------------------------------------------------------------------------ BenchMARL
def test_benchmarl_task_family_has_every_preset():
    needs("torchrl", "tensordict", "benchmarl")
    from mas_envs.integrations.benchmarl import MasEnvsTask, preset_of

    assert [preset_of(t.name) for t in MasEnvsTask] == mas_envs.list_scenarios()
    task = MasEnvsTask.SEVERE_FAULT.get_from_yaml()
    assert task.config["decision_interval"] == 10
    env = task.get_env_fun(num_envs=3, continuous_actions=True, seed=0, device="cpu")()
    assert env.batch_size == (3,) and task.max_steps(env) == 200
    assert task.group_map(env) == {"followers": list(env.scenario.agents)}
    assert "state" in task.state_spec(env) and "state" not in task.observation_spec(env)


def test_benchmarl_task_normalises_observations_and_state_by_default():
    needs("torchrl", "tensordict", "benchmarl")
    import torch
    from torchrl.envs import ObservationNorm, TransformedEnv

    from mas_envs.integrations.benchmarl import MasEnvsTask, TaskConfig

    assert TaskConfig().normalize_obs and TaskConfig().decision_interval == 10
    task = MasEnvsTask.RANDOMIZED.get_task()
    env = task.get_env_fun(num_envs=4, continuous_actions=True, seed=0, device="cpu")()
    norms = task.get_env_transforms(env)
    assert all(isinstance(t, ObservationNorm) and t.standard_normal for t in norms)
    assert [t.in_keys for t in norms] == [[("followers", "observation")], ["state"]]
    zero = lambda td: td.set(("followers", "action"), torch.zeros(4, 4, 1))  # noqa: E731
    td = TransformedEnv(env, norms[0].clone()).rollout(200, zero)
    obs = td.get(("next", "followers", "observation"))
    assert obs.abs().mean() < 3 and torch.isfinite(obs).all()  # seeded stats: O(1) inputs
    off = MasEnvsTask.RANDOMIZED.get_task(config={"normalize_obs": False})
    assert off.get_env_transforms(env) == []


def test_benchmarl_task_of_a_scenario_file_is_its_preset_with_the_file_overrides(tmp_path):
    needs("torchrl", "tensordict", "benchmarl")
    from mas_envs.integrations.benchmarl import task_of

    path = str(ROOT / "examples" / "scenarios" / "graph-general.yaml")
    ring = [{"topology": "ring"}]
    task = task_of(
        path, {"decision_interval": 5, "overrides": {"graph.randomize.topologies": ring}}
    )
    assert task.name == "RANDOMIZED_GRAPH" and task.config["decision_interval"] == 5
    over = task.config["overrides"]
    assert over["graph.observation"] == "local"  # the file's
    assert over["graph.randomize.topologies"] == ring  # the config's wins
    env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    layout = mas_envs.make_scenario(path).observation_layout
    assert env.scenario.observation_layout == layout and "neighbour_mean" in layout
    assert env.scenario.name == "graph-general"  # an override of the name, too
    assert env.observation_spec["followers", "observation"].shape == (2, 8, env.core.obs_dim)
    assert task_of("randomized").name == "RANDOMIZED"
    assert task_of("randomized").config["overrides"] == {}
    with pytest.raises(ValueError, match="not a preset"):
        task_of("no-such-preset")
    full = tmp_path / "full.yaml"
    full.write_text("name: x\nn_agents: 4\n")
    with pytest.raises(ValueError, match="base: PRESET"):
        task_of(str(full))


def test_benchmarl_script_defaults_depend_on_the_algorithm():
    """MASAC (off-policy) has its own iterations, gradient steps, batch and buffer; the options
    that do not apply to an algorithm are left out of its settings."""
    needs("torchrl", "tensordict", "benchmarl")
    from examples import benchmarl_mappo as bm

    on = bm.settings(bm.parser().parse_args([]))
    assert (on["iterations"], on["minibatch_iters"], on["minibatch"]) == (400, 4, 1000)
    assert "buffer" not in on
    off = bm.settings(bm.parser().parse_args(["--algorithm", "masac"]))
    assert {k: off[k] for k in bm.DEFAULTS["off-policy"]} == bm.DEFAULTS["off-policy"]
    assert "lmbda" not in off and "entropy_coef" not in off  # PPO's only
    given = bm.settings(bm.parser().parse_args(["--algorithm", "masac", "--minibatch", "64"]))
    assert given["minibatch"] == 64


def test_the_committed_benchmarl_run_has_the_script_defaults():
    """examples/runs/benchmarl-mappo was trained by examples/benchmarl_mappo.py with its
    defaults (seed 0) in at most 20 minutes; tests/test_example_runs.py checks it tracks."""
    needs("torchrl", "tensordict", "benchmarl")
    import json

    from examples import benchmarl_mappo

    meta = json.loads((ROOT / "examples" / "runs" / "benchmarl-mappo" / "meta.json").read_text())
    assert meta["settings"] == benchmarl_mappo.settings(benchmarl_mappo.parser().parse_args([]))
    assert meta["wall_s"] <= 1200 and meta["frames"] == 400 * 6000


def test_benchmarl_export_folds_the_normalisation_into_the_first_layer():
    needs("torchrl", "tensordict", "benchmarl")
    import torch

    from examples.benchmarl_mappo import fold_normalization

    torch.manual_seed(0)
    w, b = torch.randn(2, 5, 3), torch.randn(2, 5)  # per-agent weights
    loc, scale = torch.randn(3), torch.rand(3) + 0.1
    x = torch.randn(7, 2, 3)
    folded = fold_normalization({"0.weight": w, "0.bias": b}, loc, scale)
    want = torch.einsum("bni,noi->bno", (x - loc) / scale, w) + b
    got = torch.einsum("bni,noi->bno", x, folded["0.weight"]) + folded["0.bias"]
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("algorithm", ["ippo", "masac"])
def test_benchmarl_algorithms_run_unchanged(tmp_path, algorithm):
    needs("torchrl", "tensordict", "benchmarl")
    from examples import benchmarl_mappo

    out = benchmarl_mappo.main(["--algorithm", algorithm, "--iterations", "2", "--n-envs", "4",
                                "--frames-per-batch", "400", "--minibatch", "100",
                                "--minibatch-iters", "2", "--out", str(tmp_path / algorithm)])  # fmt: skip
    assert out == 0 and (tmp_path / algorithm / "actor.pt").exists()


def test_benchmarl_mappo_trains_and_is_compared_on_the_same_metrics(tmp_path):
    needs("torchrl", "tensordict", "benchmarl")
    import json

    from examples import benchmarl_mappo
    from training.cli.policies import policy_method
    from training.evaluation.compare import compare
    from training.policy import load_policy

    run = tmp_path / "benchmarl-mappo"
    benchmarl_mappo.main(["--iterations", "3", "--n-envs", "8", "--frames-per-batch", "800",
                          "--minibatch", "200", "--minibatch-iters", "4", "--out", str(run)])  # fmt: skip
    meta = json.loads((run / "meta.json").read_text())
    assert meta["frames"] == 2400 and meta["algorithm"] == "mappo"
    assert meta["observation_norm"] == "folded into layer 0" and meta["wall_s"] > 0
    assert [line["iteration"] for line in meta["log"][:-1]] == [0, 1, 2]
    pol = load_policy(run)
    assert pol.decision_interval == 10 and pol.name == "benchmarl-mappo:benchmarl-mappo"
    res = compare(["paper-fault-attack"], ["zero"], 2, tmp_path / "cmp", policies=[policy_method(run)],
                  figures=False, progress=False, log=lambda s: None)  # fmt: skip
    m = res["scenarios"]["paper-fault-attack"]["controllers"][pol.name]
    assert set(m) >= {"settling_time", "steady_state_error", "control_effort"}
    pol.bind(mas_envs.BatchedCore(mas_envs.make_scenario("randomized", n_agents=3)))  # shared
    with pytest.raises(ValueError, match="followers"):  # another observation layout
        pol.bind(mas_envs.BatchedCore(mas_envs.make_scenario("randomized-graph")))


# ------------------------------------------------------------------------------ PettingZoo lean
def test_lean_info_parallel_env_under_torchrl_pettingzoo_wrapper():
    needs("torchrl", "tensordict")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    full = mas_envs.parallel_env("paper-fault-attack")
    lean = mas_envs.parallel_env("paper-fault-attack", lean_info=True)
    assert not full.lean_info and lean.lean_info
    (_o1, i1), (_o2, i2) = full.reset(seed=3), lean.reset(seed=3)
    assert i2 == {a: {} for a in lean.possible_agents} and "state" in i1["follower_1"]
    act = {a: np.array([0.2], np.float32) for a in lean.possible_agents}
    s1, s2 = full.step(act), lean.step(act)
    assert s1[1] == s2[1] and s2[4] == {a: {} for a in lean.possible_agents}
    assert lean.last_result.tracking_error[0, 0] == s1[4]["follower_1"]["tracking_error"]
    env = PettingZooWrapper(mas_envs.parallel_env("paper-fault-attack", lean_info=True),
                            use_mask=False)  # fmt: skip
    check_env_specs(env, seed=0)
    assert "info" not in env.observation_spec["follower"].keys()
