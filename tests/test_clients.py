"""Real clients, unchanged: TorchRL (PettingZooWrapper, GymEnv, its MAPPO recipe) and RLlib
(multi-agent PPO, one shared policy) on the envs, and their trained policies measured with
``compare`` on the same metrics as the analytic controllers. Needs the ``clients`` extra
(``pip install -e ".[dev,clients]"``; CI runs it in a second virtual environment)."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

import mas_envs
from tests.conftest import ROOT
from tests.helpers import needs

sys.path.insert(0, str(ROOT))  # the examples/ folder as a package


# ------------------------------------------------------------------------------ TorchRL
@pytest.mark.parametrize("preset", mas_envs.list_scenarios())
def test_torchrl_pettingzoo_wrapper_passes_its_spec_check(preset):
    needs("torchrl", "tensordict")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(mas_envs.parallel_env(preset, decision_interval=10), use_mask=False)
    check_env_specs(env, seed=0)
    td = env.rollout(20)
    n = mas_envs.make_scenario(preset).n_agents
    assert td["next", "follower", "observation"].shape[-2:] == (n, env.observation_spec[
        "follower", "observation"].shape[-1])  # fmt: skip


def test_torchrl_gymenv_builds_from_the_registered_id():
    needs("torchrl")
    from torchrl.envs.libs.gym import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv(mas_envs.GYM_ID, scenario="severe-fault")  # TorchRL passes frameskip=1
    check_env_specs(env, seed=0)


def test_torchrl_mappo_trains_and_is_compared_on_the_same_metrics(tmp_path):
    needs("torchrl", "tensordict")
    from examples import torchrl_mappo
    from training.evaluation.compare import compare

    t0 = time.perf_counter()
    torchrl_mappo.main(["--iterations", "2", "--frames-per-batch", "400", "--minibatch", "200",
                        "--epochs", "1", "--out", str(tmp_path / "mappo")])  # fmt: skip
    train_s = time.perf_counter() - t0
    pol = torchrl_mappo.load_actor(tmp_path / "mappo" / "actor.pt")
    assert pol.decision_interval == 10
    res = compare(["paper-fault-attack"], ["zero"], 2, tmp_path / "cmp", policies=[pol],
                  figures=False, progress=False, log=lambda s: None)  # fmt: skip
    m = res["scenarios"]["paper-fault-attack"]["controllers"][pol.name]
    assert set(m) >= {"settling_time", "steady_state_error", "control_effort"}
    # the bare env next to TorchRL's rollout of it, for the closing note
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    env = PettingZooWrapper(mas_envs.parallel_env("paper-fault-attack"), use_mask=False)
    env.rollout(10)
    t0 = time.perf_counter()
    n = env.rollout(500, break_when_any_done=False).numel()
    torchrl_fps = n / (time.perf_counter() - t0)
    bare = mas_envs.parallel_env("paper-fault-attack")
    bare.reset(seed=0)
    zero = {a: np.zeros(1, np.float32) for a in bare.possible_agents}
    t0 = time.perf_counter()
    for _ in range(500):
        bare.step(zero)
    bare_fps = 500 / (time.perf_counter() - t0)
    print(f"\nTorchRL MAPPO 2 iterations: {train_s:.1f} s; rollout steps/s TorchRL "
          f"{torchrl_fps:.0f} vs bare ParallelEnv {bare_fps:.0f}")  # fmt: skip


# ------------------------------------------------------------------------------ RLlib
def test_rllib_ppo_shared_policy_trains_and_is_compared(tmp_path):
    needs("ray", "torch")
    pytest.importorskip("ray.rllib", reason="ray[rllib] is not installed")
    from examples import rllib_ppo
    from training.evaluation.compare import compare

    t0 = time.perf_counter()
    rllib_ppo.main(["--iterations", "2", "--batch", "800", "--minibatch", "200", "--epochs", "1",
                    "--env-runners", "1", "--out", str(tmp_path / "rllib")])  # fmt: skip
    wall = time.perf_counter() - t0
    pol = rllib_ppo.load_checkpoint(tmp_path / "rllib")
    res = compare(["paper-nominal"], ["zero"], 2, tmp_path / "cmp", policies=[pol], figures=False,
                  progress=False, log=lambda s: None)  # fmt: skip
    m = res["scenarios"]["paper-nominal"]["controllers"][pol.name]
    assert set(m) >= {"settling_time", "steady_state_error", "control_effort"}
    import json

    log = json.loads((tmp_path / "rllib" / "mas_envs.json").read_text())["log"]
    assert log[-1]["env_steps"] >= 1600
    print(
        f"\nRLlib PPO (1 remote env runner): 2 iterations in {wall:.0f} s, "
        f"{log[-1]['iteration_s']:.1f} s per iteration"
    )
