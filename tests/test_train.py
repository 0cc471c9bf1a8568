"""``mas-envs train`` (training/train.py) end to end through the command line: the run
directory, resuming, refusing an existing run, configuration errors before any training,
seeding, the evaluation of a diverged episode, the off-policy learners, and the central mode's
env (the Gymnasium view)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

import mas_envs  # noqa: E402
from tests.conftest import QUICK, SCENARIO, D, N  # noqa: E402
from tests.helpers import copy_run, short_config, train_argv, write_config  # noqa: E402
from training.cli.main import main  # noqa: E402
from training.config import TrainConfig  # noqa: E402
from training.evaluation.rollout import rollout  # noqa: E402
from training.policy import load_policy  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# -------------------------------------------------------------------------------------- the run
def test_train_writes_a_complete_run(run):
    for name in ("model.zip", "config.yaml", "normalize.npz", "meta.json"):
        assert (run / name).is_file(), name
    assert not (run / "vecnormalize.pkl").exists()  # nothing pickled is written or read
    # config.yaml is exactly the configuration trained: YAML < flags, and it round-trips
    cfg = TrainConfig.from_yaml(run / "config.yaml")
    expected = TrainConfig(**QUICK).updated(
        algo="ppo", scenario=SCENARIO, timesteps=3000, n_envs=4, seed=0
    )
    assert cfg == expected
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    meta = json.loads((run / "meta.json").read_text())
    assert meta["format"] == "mas-envs-run/3"
    assert meta["obs_dim"] == 8 and meta["n_agents"] == 4
    assert 3000 <= meta["num_timesteps"] < 3000 + 512  # whole PPO rollouts
    assert meta["observation_layout"]["x_measured"] == [1, 3]
    assert {"stable_baselines3", "torch", "numpy"} <= set(meta["versions"])
    assert meta["tuned_on_suite"] is None  # tuned on no benchmark task (docs/benchmark.md)
    with np.load(run / "normalize.npz") as z:
        assert z["obs_mean"].shape == (8,) and z["obs_var"].shape == (8,)
        assert np.all(z["obs_var"] > 0) and float(z["clip_obs"]) > 0
        assert float(z["obs_count"]) > 3000 and bool(z["norm_obs"]) and not bool(z["norm_reward"])
    # checkpoints (model + VecNormalize statistics), every 1500 steps
    ckpts = sorted((run / "checkpoints").glob("ppo_*_steps.zip"))
    assert len(ckpts) == 2
    assert len(list((run / "checkpoints").glob("ppo_normalize_*_steps.npz"))) == 2
    # evaluations: eval.jsonl and the same numbers in TensorBoard under eval/
    records = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    assert [r["timesteps"] >= 1500 * (k + 1) for k, r in enumerate(records)] == [True, True]
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = list((run / "tb").rglob("events.out.tfevents.*"))
    assert len(events) == 1
    acc = EventAccumulator(str(events[0]))
    acc.Reload()
    assert "eval/steady_state_error" in acc.Tags()["scalars"]
    sse = [e.value for e in acc.Scalars("eval/steady_state_error")]
    np.testing.assert_allclose(sse, [r["steady_state_error"] for r in records], rtol=1e-6)
    for key in ("settling_time", "control_effort", "iae", "diverged", "mean_return"):
        assert f"eval/{key}" in acc.Tags()["scalars"]


def test_a_run_without_observation_normalisation_saves_loads_and_resumes(tmp_path):
    """``normalize_obs: false``: SB3 keeps no observation statistics, and the run is still
    written in full (normalize.npz says so), loads raw observations and resumes."""
    cfg = write_config(
        tmp_path / "c.yaml", **{**QUICK, "normalize_obs": False, "checkpoint_freq": 400}
    )
    out = tmp_path / "raw"
    assert main(train_argv(out, cfg, 400)) == 0
    with np.load(out / "normalize.npz") as z:
        assert not bool(z["norm_obs"]) and z["obs_mean"].shape == (0,)
    assert list((out / "checkpoints").glob("ppo_normalize_*_steps.npz"))
    pol = load_policy(out)
    obs = np.random.default_rng(0).normal(size=(1, N, D)).astype(np.float32)
    a, _ = pol.model.predict(obs.reshape(N, D), deterministic=True)
    np.testing.assert_array_equal(
        pol.act_batch(obs).reshape(N, -1), np.clip(a, -1, 1).reshape(N, -1)
    )
    assert main(["train", "--resume", str(out), "--timesteps", "900", "--no-progress"]) == 0
    assert json.loads((out / "meta.json").read_text())["num_timesteps"] >= 900
    # its statistics do not restore into an env that normalises: the files name the mismatch
    from stable_baselines3.common.vec_env import VecNormalize

    from mas_envs.integrations.vec_env import MultiAgentVecEnv
    from training.run_dir import RunError, restore_normalization

    venv = VecNormalize(MultiAgentVecEnv("paper-fault-attack", n_envs=1), norm_obs=True)
    with pytest.raises(RunError, match="normalisation off in the file, on in the config"):
        restore_normalization(venv, out / "normalize.npz")


@pytest.mark.slow
def test_resume_continues_to_more_timesteps_with_the_same_config(run, tmp_path):
    resumed = copy_run(run, tmp_path)
    before = json.loads((resumed / "meta.json").read_text())["num_timesteps"]
    argv = ["train", "--resume", str(resumed), "--timesteps", "4500", "--no-progress"]
    assert main(argv) == 0
    after = json.loads((resumed / "meta.json").read_text())["num_timesteps"]
    assert before < 4500 <= after < 4500 + 512
    cfg = TrainConfig.from_yaml(resumed / "config.yaml")
    assert cfg == TrainConfig.from_yaml(run / "config.yaml").updated(timesteps=4500)
    log = [json.loads(line) for line in (resumed / "train_log.jsonl").read_text().splitlines()]
    assert [entry["resumed"] for entry in log] == [False, True]
    assert log[-1]["timesteps"] == after
    # the evaluation schedule continues (every 1500 steps), it does not restart at 0
    steps = [json.loads(line)["timesteps"] for line in (resumed / "eval.jsonl").open()]
    assert len(steps) == 3 and 4500 <= steps[2] < 4500 + 16, steps
    load_policy(resumed).act_batch(np.zeros((1, 4, 8), np.float32))
    # nothing left to do: a clear message, nothing rewritten
    mtime = (resumed / "model.zip").stat().st_mtime_ns
    assert main(argv) == 0
    assert (resumed / "model.zip").stat().st_mtime_ns == mtime


# --------------------------------------------------------------------------------------- errors
def cli_error(argv, capsys) -> str:
    """The error message of a failing ``main(argv)``: ``main`` prints known errors and returns 2
    (argparse exits with 2); anything else propagates (see the FileExistsError test)."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    assert rc == 2
    return capsys.readouterr().err


@pytest.mark.slow
def test_training_into_an_existing_run_without_resume_fails(run, capsys):
    model = (run / "model.zip").read_bytes()
    config = (run / "config.yaml").read_text()
    # NOTE: training.cli.main.main catches ValueError/KeyError/TypeError/FileNotFoundError only, so
    # this FileExistsError propagates as a traceback instead of "mas-envs train: error: ..."
    try:
        msg = cli_error(train_argv(run, timesteps=6000), capsys)
    except FileExistsError as exc:
        msg = str(exc)
    assert "already holds a trained run" in msg and "--resume" in msg
    assert (run / "model.zip").read_bytes() == model
    assert (run / "config.yaml").read_text() == config


@pytest.fixture
def no_training(monkeypatch):
    """Fail the test if a model is built (errors must come before any training)."""
    import training.train

    def forbidden(*args, **kwargs):
        raise AssertionError("training started despite a configuration error")

    monkeypatch.setattr(training.train, "build_model", forbidden)
    monkeypatch.setattr(training.train, "make_vec_env", forbidden)


@pytest.mark.parametrize(
    ("yaml_fields", "flags", "match"),
    [
        pytest.param({"n_step": 64}, [], r"unknown .*'n_step'.*did you mean 'n_steps'", id="yaml-key"),
        pytest.param({"algo": "ppo2"}, [], r"algo.*did you mean 'ppo'", id="yaml-algo"),
        pytest.param({}, ["--algo", "a2c"], r"invalid choice: 'a2c'", id="flag-algo"),
        pytest.param({}, ["--timesteps", "-5"], r"timesteps = -5 .*integer >= 1", id="negative-timesteps"),
        pytest.param({"timesteps": 0}, [], r"timesteps = 0 ", id="zero-timesteps"),
        pytest.param({}, ["--residual", "adaptive-fuzy"], r"unknown controller 'adaptive-fuzy'; did you mean 'adaptive-fuzzy'", id="residual"),
        pytest.param({}, ["--scenario", "paper-fault-atack"], r"did you mean 'paper-fault-attack'", id="scenario"),
        pytest.param({"residual_scale": 3.0}, [], r"residual_scale = 3.0 is out of range", id="residual-scale"),
    ],
)  # fmt: skip
def test_configuration_errors_are_clear_and_come_before_training(
    yaml_fields, flags, match, tmp_path, capsys, no_training
):
    cfg = write_config(tmp_path / "cfg.yaml", **yaml_fields)
    argv = ["train", "--config", str(cfg), "--out", str(tmp_path / "out"), "--no-progress", *flags]
    msg = cli_error(argv, capsys)
    assert re.search(match, msg), msg
    assert not (tmp_path / "out").exists()


# -------------------------------------------------------------------------- seeding, evaluation
@pytest.mark.slow
def test_same_seed_gives_identical_runs(tmp_path):
    """Same seed, same steps -> identical evaluations, normalisation statistics and parameters.
    PyTorch MLPs on the CPU are deterministic run to run (same process, same thread count),
    so this is asserted exactly."""
    import torch

    from training.train import build_model, make_vec_env, train

    cfg = short_config(eval_freq=512)  # one evaluation, at the end
    dirs = [train(cfg, tmp_path / f"r{k}", progress_bar=False).out for k in range(2)]
    evals = [
        [json.loads(line) for line in (d / "eval.jsonl").read_text().splitlines()] for d in dirs
    ]
    assert len(evals[0]) == 1
    for e in evals:
        assert e[0].pop("wall_s") > 0  # wall time differs run to run; the rest is exact
    assert evals[0] == evals[1]
    params = [load_policy(d).model.policy.state_dict() for d in dirs]
    assert params[0].keys() == params[1].keys()
    for k in params[0]:
        torch.testing.assert_close(params[0][k], params[1][k], rtol=0, atol=0, msg=k)
    with np.load(dirs[0] / "normalize.npz") as z0, np.load(dirs[1] / "normalize.npz") as z1:
        for k in z0.files:
            np.testing.assert_array_equal(z0[k], z1[k])
    m = [json.loads((d / "meta.json").read_text())["num_timesteps"] for d in dirs]
    assert m[0] == m[1] == 512
    # the runs did train (parameters moved from the seeded initialisation) and the seed matters
    init = build_model(cfg, make_vec_env(cfg), None).policy.state_dict()
    other = build_model(cfg.updated(seed=6), make_vec_env(cfg), None).policy.state_dict()
    assert any(not torch.equal(params[0][k], init[k]) for k in init)
    assert any(not torch.equal(other[k], init[k]) for k in init)


@pytest.mark.slow
def test_evaluation_counts_a_diverged_episode_with_the_scenario_limits(tmp_path):
    """train.evaluate: a policy that diverges scores the evaluation scenario's duration as
    settling time and its x_limit as SSE (not a fixed 20)."""
    import mas_envs
    from training.train import evaluate

    sc = mas_envs.make_scenario(SCENARIO, duration=12.0, x_limit=15.0)
    path = tmp_path / "short.yaml"
    sc.to_yaml(path)

    class FullThrottle:  # always +1: every follower leaves the box
        def predict(self, obs, deterministic=True):
            return np.ones((len(obs), 1), np.float32), None

    cfg = short_config(eval_scenario=str(path), normalize_obs=False, eval_seeds=2)
    rec = evaluate(cfg, FullThrottle(), venv=None)
    assert rec["diverged"] == 1.0
    assert rec["settling_time"] == 12.0 and rec["steady_state_error"] == 15.0
    assert np.isfinite(rec["iae"]) and np.isfinite(rec["control_effort"])


# -------------------------------------------------------------------------- off-policy learners
@pytest.mark.parametrize("algo", ["sac", "td3", "tqc", "crossq"])
@pytest.mark.slow
def test_off_policy_run_trains_loads_and_acts_within_its_limit(tmp_path, algo):
    """A tiny SAC / TD3 / TQC / CrossQ run through the CLI: the model's action space is the
    configured Box(-s, s), the loaded policy's actions stay inside it, and it evaluates."""
    import mas_envs

    if algo in ("tqc", "crossq"):
        pytest.importorskip("sb3_contrib")
    quick = {"n_envs": 1, "learning_starts": 64, "batch_size": 32, "gradient_steps": 1,
             "buffer_size": 2000, "eval_freq": 400, "eval_seeds": 1, "checkpoint_freq": 10_000}  # fmt: skip
    cfg = write_config(tmp_path / "q.yaml", **quick)
    out = tmp_path / algo
    argv = ["train", "--algo", algo, "--scenario", SCENARIO, "--timesteps", "400", "--seed", "0",
            "--config", str(cfg), "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    pol = load_policy(out)
    lim = TrainConfig(algo=algo).action_limit
    assert pol.config.algo == algo and pol.config.action_limit == lim
    space = pol.model.action_space
    assert np.allclose(space.low, -lim) and np.allclose(space.high, lim)
    run = rollout(pol, mas_envs.make_scenario(SCENARIO, duration=2.0), [0, 1])
    assert np.abs(run.u_commanded).max() <= lim * 50.0 + 1e-4
    assert len((out / "eval.jsonl").read_text().splitlines()) == 1
    if algo == "td3":  # the loaded model keeps the penalised actor objective it trained with
        from training.td3_policy import ActorObjectiveCritic

        assert isinstance(pol.model.critic, ActorObjectiveCritic)
        assert pol.model.critic.action_penalty == pol.config.action_penalty == 1.0


# --------------------------------------------------------------------------------- central mode
@pytest.mark.slow
def test_central_mode_trains_on_the_gymnasium_view():
    from training.config import TrainConfig
    from training.train import make_vec_env

    cfg = TrainConfig(mode="central", n_envs=2, scenario="paper-fault-attack", seed=3)
    venv = make_vec_env(cfg)
    assert isinstance(venv, DummyVecEnv) and venv.num_envs == 2
    assert venv.observation_space.shape == (N * D,) and venv.action_space.shape == (N,)
    obs = venv.reset()
    env = mas_envs.LeaderFollowerEnv("paper-fault-attack")
    np.testing.assert_array_equal(obs[1], env.reset(seed=4)[0])  # env e seeded seed + e
    model = PPO("MlpPolicy", VecNormalize(VecMonitor(venv)), n_steps=128, batch_size=64,
                n_epochs=1, seed=0, verbose=0)  # fmt: skip
    model.learn(256)
    assert model.num_timesteps == 256
    res = make_vec_env(cfg.updated(residual="adaptive-fuzzy"))
    res.reset()
    _, r, _, _ = res.step(np.zeros((2, N), np.float32))
    assert r.shape == (2,) and np.all(np.isfinite(r))
