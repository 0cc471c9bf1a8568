"""A recurrent policy (``--algo recurrent-ppo``, sb3-contrib RecurrentPPO): evaluation carries
its LSTM state from decision to decision and resets it with the episode, exactly as the
training env did — checked against a replay in the env training built, with the state carried
by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("sb3_contrib")

from tests.conftest import QUICK, SCENARIO  # noqa: E402
from tests.helpers import write_config  # noqa: E402
from training.cli.main import main  # noqa: E402
from training.config import TrainConfig  # noqa: E402
from training.evaluation.rollout import rollout  # noqa: E402
from training.policy import load_policy  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def lstm_run(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("recurrent")
    cfg = write_config(tmp / "q.yaml", **QUICK, decision_interval=5, lstm_hidden_size=16)
    out = tmp / "run"
    argv = ["train", "--algo", "recurrent-ppo", "--scenario", SCENARIO, "--timesteps", "1000",
            "--n-envs", "4", "--seed", "0", "--out", str(out), "--no-progress",
            "--config", str(cfg)]  # fmt: skip
    assert main(argv) == 0
    return out


def _replay(run_dir: Path, seed: int, carry: bool) -> np.ndarray:
    """Follower 1's x_1 after every decision in the env training built (saved VecNormalize),
    the model's LSTM state carried by hand (``carry``) or dropped at every decision."""
    from training.train import _wrap, make_vec_env

    cfg = TrainConfig.from_yaml(run_dir / "config.yaml")
    venv = _wrap(cfg, make_vec_env(cfg, 1, seed), run_dir / "normalize.npz")
    venv.training, venv.norm_reward = False, False
    model = load_policy(run_dir).model
    obs, xs, done = venv.reset(), [], False
    state, starts = None, np.ones(venv.num_envs, bool)
    core = venv.unwrapped.core
    while not done:
        a, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        state = state if carry else None
        starts = np.zeros_like(starts)
        obs, _, dones, _ = venv.step(a)
        done = bool(dones[0])
        xs.append(core.x[0, 0, 0] if not done else np.nan)
    return np.array(xs[:-1])


def test_evaluation_carries_the_lstm_state_of_training(lstm_run):
    pol = load_policy(lstm_run)
    assert pol.config.algo == "recurrent-ppo" and pol.model.__class__.__name__ == "RecurrentPPO"
    run = rollout(pol, SCENARIO, [11])
    x_train = _replay(lstm_run, 11, carry=True)
    x_eval = run.state[0, 0, 0, 5::5][: len(x_train)]
    assert len(x_train) > 100
    np.testing.assert_allclose(x_eval, x_train, rtol=0, atol=1e-6)
    # the state matters: dropping it at every decision gives another trajectory
    x_stateless = _replay(lstm_run, 11, carry=False)
    assert np.abs(x_stateless - x_train).max() > 1e-3


def _first(run_dir: Path, obs: np.ndarray) -> np.ndarray:
    """A freshly loaded policy's first decision on ``obs``."""
    return load_policy(run_dir).act_batch(obs)


def test_a_masked_reset_restarts_only_the_masked_envs_memory(lstm_run):
    pol = load_policy(lstm_run)
    rng = np.random.default_rng(0)
    obs = [rng.normal(size=(2, pol.n_agents, pol.obs_dim)).astype(np.float32) for _ in range(4)]
    for o in obs[:3]:
        pol.act_batch(o)
    pol.reset(np.array([True, False]))
    a = pol.act_batch(obs[3])
    # env 0 after its reset decides as a fresh policy does
    np.testing.assert_allclose(a[0], _first(lstm_run, obs[3][:1])[0], rtol=0, atol=1e-6)
    # env 1 kept its memory: as a policy that saw only env 1's three observations before
    cont = load_policy(lstm_run)
    for o in obs[:3]:
        cont.act_batch(o[1:])
    np.testing.assert_allclose(a[1], cont.act_batch(obs[3][1:])[0], rtol=0, atol=1e-6)
    # and that memory changes the action (the test would pass trivially otherwise)
    assert np.abs(a[1] - _first(lstm_run, obs[3][1:])[0]).max() > 1e-4


@pytest.mark.parametrize("bad", [0, -4, 2.5, True])
def test_lstm_hidden_size_must_be_a_positive_integer(bad):
    from mas_envs.config.validation import TrainConfigError

    with pytest.raises(TrainConfigError, match="lstm_hidden_size"):
        TrainConfig(algo="recurrent-ppo", lstm_hidden_size=bad)
