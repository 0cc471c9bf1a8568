"""``mas-envs train`` end to end through the command line: the run directory, loading it as a
policy, comparing it with the analytic controllers, resuming, seeding and the error paths."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cli.main import main  # noqa: E402
from evaluation.rollout import rollout  # noqa: E402
from training.config import TrainConfig  # noqa: E402
from training.policy import load_policy  # noqa: E402

SCENARIO = "paper-fault-attack"
#: quick settings: 16 slots × 32 steps = 512 steps per PPO rollout, 2 evaluations, 2 checkpoints
QUICK = {
    "n_steps": 32,
    "batch_size": 256,
    "n_epochs": 2,
    "eval_freq": 1500,
    "eval_seeds": 2,
    "checkpoint_freq": 1500,
}


@pytest.fixture(autouse=True, scope="module")
def one_torch_thread():
    """Small MLPs on a shared 2-core machine: one intra-op thread is ~10x faster than two
    (oversubscription); the results are the same."""
    torch = pytest.importorskip("torch")
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def write_config(path: Path, **fields) -> Path:
    import yaml

    path.write_text(yaml.safe_dump(fields))
    return path


def train_argv(out: Path, config: Path | None = None, timesteps=3000, *extra: str) -> list[str]:
    argv = ["train", "--algo", "ppo", "--scenario", SCENARIO, "--timesteps", str(timesteps),
            "--n-envs", "4", "--seed", "0", "--out", str(out), "--no-progress"]  # fmt: skip
    if config is not None:
        argv += ["--config", str(config)]
    return argv + list(extra)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """One quick PPO run through the CLI, shared by the tests that only read it."""
    tmp = tmp_path_factory.mktemp("train")
    cfg = write_config(tmp / "quick.yaml", **QUICK)
    assert main(train_argv(tmp / "run", cfg)) == 0
    return tmp / "run"


def copy_run(run: Path, tmp_path: Path) -> Path:
    dst = tmp_path / run.name
    shutil.copytree(run, dst)
    return dst


# ------------------------------------------------------------------------------ the run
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


def test_load_policy_acts_through_every_call_form_deterministically(run):
    import mas_envs

    pol = load_policy(run)
    for method in ("act", "act_batch", "predict", "reset"):
        assert callable(getattr(pol, method)), method
    assert pol.name == "ppo:run"
    env = mas_envs.parallel_env(SCENARIO)
    obs, _ = env.reset(seed=0)
    pol.reset()
    a = pol.act(obs)
    assert set(a) == set(env.possible_agents)
    assert all(v.shape == (1,) and v.dtype == np.float32 and -1 <= v[0] <= 1 for v in a.values())
    core = mas_envs.BatchedCore(mas_envs.make_scenario(SCENARIO), 3)
    batch = core.reset(seeds=[0, 1, 2])
    ab = pol.act_batch(batch)
    assert ab.shape == (3, 4)
    np.testing.assert_array_equal(ab[0], np.concatenate([a[k] for k in env.possible_agents]))
    np.testing.assert_array_equal(pol.act_batch(batch), ab)  # deterministic
    slots, _ = pol.predict(batch.reshape(12, 8), episode_start=np.ones(12, bool))
    assert slots.shape == (12, 1)
    np.testing.assert_array_equal(slots.reshape(3, 4), ab.astype(np.float32))
    # it is the SB3 model on observations normalised with the saved statistics
    with np.load(run / "normalize.npz") as z:
        norm = (batch - z["obs_mean"]) / np.sqrt(z["obs_var"] + z["epsilon"])
        norm = np.clip(norm, -z["clip_obs"], z["clip_obs"]).astype(np.float32)
    raw, _ = pol.model.predict(norm.reshape(12, 8), deterministic=True)
    np.testing.assert_allclose(ab, np.clip(raw.reshape(3, 4), -1, 1), rtol=0, atol=1e-7)
    # a fresh load, a (3 s) rollout: identical
    short = mas_envs.make_scenario(SCENARIO, duration=3.0)
    r1 = rollout(pol, short, [0])
    r2 = rollout(load_policy(run), short, [0])
    np.testing.assert_array_equal(r1.u_commanded, r2.u_commanded)
    assert np.abs(r1.u_commanded).max() > 0


@pytest.mark.slow
def test_compare_puts_the_learned_policy_next_to_the_controllers(run, tmp_path):
    out = tmp_path / "cmp"
    argv = ["compare", "--scenario", SCENARIO, "--controllers", "zero", "--seeds", "2",
            "--policy", str(run), "--out", str(out), "--no-figures", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    ctls = results["scenarios"][SCENARIO]["controllers"]
    assert list(ctls) == ["zero", "ppo:run"]
    direct = rollout(load_policy(run), SCENARIO, [0, 1]).metrics()
    from evaluation.compare import METRICS

    for key, mkey in METRICS.items():
        got = np.array([float(v) for v in ctls["ppo:run"][key]["per_seed"]])
        np.testing.assert_array_equal(got, np.asarray(direct[mkey], float).reshape(-1), key)
    assert ctls["ppo:run"]["steady_state_error"] != ctls["zero"]["steady_state_error"]
    assert "ppo:run" in (out / "results.md").read_text()
    assert (out / "runs" / f"{SCENARIO}__ppo_run.npz").is_file()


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
    # NOTE: cli.main.main catches ValueError/KeyError/TypeError/FileNotFoundError only, so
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


# ------------------------------------------------------------------------------ load_policy errors
@pytest.mark.parametrize(
    ("keep", "match"),
    [
        pytest.param(
            0.5,
            r"model\.zip (is a damaged zip|is a zip archive but not a Stable-Baselines3|is not a Stable-Baselines3 model: not a zip archive)",
            id="half",
        ),
        pytest.param(
            100,
            r"model\.zip is not a Stable-Baselines3 model: not a zip archive .*truncated",
            id="100-bytes",
        ),
        pytest.param(0, r"model\.zip is not a Stable-Baselines3 model", id="empty"),
    ],
)
@pytest.mark.slow
def test_load_policy_errors_name_the_file(run, tmp_path, keep, match):
    with pytest.raises(FileNotFoundError, match=r"policy .*nowhere does not exist"):
        load_policy(tmp_path / "nowhere")
    bad = copy_run(run, tmp_path)
    data = (bad / "model.zip").read_bytes()
    n = int(len(data) * keep) if isinstance(keep, float) else keep
    (bad / "model.zip").write_bytes(data[:n])  # an interrupted copy
    with pytest.raises(ValueError, match=match):
        load_policy(bad)
    with pytest.raises(ValueError, match=match):
        load_policy(bad / "model.zip")  # the zip path form too
    (bad / "model.zip").write_bytes(data)
    load_policy(bad)  # restored: loads again


@pytest.mark.parametrize("how", ["graph-layout", "renamed-field", "format"])
@pytest.mark.slow
def test_load_policy_rejects_a_meta_json_of_another_layout(run, tmp_path, how):
    import mas_envs

    bad = copy_run(run, tmp_path)
    meta = json.loads((bad / "meta.json").read_text())
    if how == "graph-layout":  # the layout of a graph-mode (DoS) run: another observation size
        core = mas_envs.BatchedCore(mas_envs.make_scenario("dos"), 1)
        meta["observation_layout"] = {k: [v.start, v.stop] for k, v in core.layout.items()}
        meta["obs_dim"] = core.obs_dim
        match = r"model\.zip.*observation shape.*different runs"
    elif how == "renamed-field":  # same size, another meaning
        lay = meta["observation_layout"]
        lay["error_local"] = lay.pop("error_measured")
        match = r"trained on observations .*error_local"
    else:
        meta["format"] = "mas-envs-run/0"
        match = r"meta\.json: run format 'mas-envs-run/0' is not one of mas-envs-run/2, mas-envs-run/3.*another version"
    (bad / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=match):
        load_policy(bad)


# ------------------------------------------------------------------------------ residual, seeding
def short_config(**changes) -> TrainConfig:
    return TrainConfig(
        algo="ppo", scenario=SCENARIO, timesteps=512, n_envs=2, seed=5, n_steps=32,
        batch_size=128, n_epochs=2, eval_freq=256, eval_seeds=1, checkpoint_freq=10_000,
    ).updated(**changes)  # fmt: skip


@pytest.mark.slow
def test_residual_run_trains_loads_and_acts(tmp_path):
    import controllers
    import mas_envs

    cfg = write_config(tmp_path / "res.yaml", **short_config(eval_freq=10_000).to_dict())
    out = tmp_path / "residual"
    argv = ["train", "--config", str(cfg), "--residual", "adaptive-fuzzy", "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    pol = load_policy(out)
    assert pol.config.residual == "adaptive-fuzzy" and pol.config.residual_scale == 0.2
    core = mas_envs.BatchedCore(mas_envs.make_scenario(SCENARIO), 2)
    obs = core.reset(seeds=[0, 1])
    pol.reset()
    a = pol.act_batch(obs)
    ctl = controllers.make("adaptive-fuzzy", core, n_envs=2)
    ctl.reset()
    base = ctl.act_batch(obs)
    # the action is the controller's plus a correction of at most residual_scale
    assert a.shape == (2, 4) and np.all(np.abs(a) <= 1)
    assert np.all(np.abs(a - base) <= 0.2 + 1e-6)
    assert set(pol.estimates) == set(ctl.estimates) != set()
    run = rollout(pol, mas_envs.make_scenario(SCENARIO, duration=3.0), [0])
    assert not run.diverged.any() and np.abs(run.u_commanded).max() > 0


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


# ------------------------------------------------------------------------------ decision interval
def _replay_in_training_env(run_dir: Path, seed: int) -> np.ndarray:
    """Step the env exactly as training built it (VecEnv, frame stack, saved VecNormalize)
    with the saved model; return follower 1's x_1 after every decision."""
    from training.train import _wrap, make_vec_env

    cfg = TrainConfig.from_yaml(run_dir / "config.yaml")
    venv = _wrap(cfg, make_vec_env(cfg, 1, seed), run_dir / "normalize.npz")
    venv.training, venv.norm_reward = False, False
    model = load_policy(run_dir).model
    obs, xs, done = venv.reset(), [], False
    core = venv.unwrapped.core
    while not done:
        a, _ = model.predict(obs, deterministic=True)
        obs, _, dones, _ = venv.step(a)
        done = bool(dones[0])
        xs.append(core.x[0, 0, 0] if not done else np.nan)
    return np.array(xs[:-1])


@pytest.mark.parametrize("stack", [1, 3])
@pytest.mark.slow
def test_evaluation_replays_the_held_actions_of_training(tmp_path, stack):
    """rollout(load_policy(run)) asks the policy every decision_interval steps and holds its
    action (with the frame stack of training): the trajectory of the training env itself."""
    cfg = write_config(tmp_path / "q.yaml", **QUICK, decision_interval=5, frame_stack=stack)
    out = tmp_path / f"run{stack}"
    assert main(train_argv(out, cfg, 1000)) == 0
    pol = load_policy(out)
    assert pol.decision_interval == 5 and pol.config.frame_stack == stack
    run = rollout(pol, SCENARIO, [11])
    x_train = _replay_in_training_env(out, 11)
    x_eval = run.state[0, 0, 0, 5::5][: len(x_train)]
    assert len(x_train) > 100
    np.testing.assert_allclose(x_eval, x_train, rtol=0, atol=1e-6)
    u = run.u_commanded[0, 0]
    np.testing.assert_array_equal(u[:100].reshape(20, 5), np.repeat(u[:100:5, None], 5, axis=1))


@pytest.mark.slow
def test_a_run_is_not_evaluated_at_another_rate_or_time_step(run, tmp_path, capsys):
    from mas_envs import make_scenario

    with pytest.raises(ValueError, match=r"trained with control_dt = 0.01 s.*control_dt = 0.02"):
        load_policy(run, scenario=make_scenario(SCENARIO, control_dt=0.02))
    argv = ["compare", "--scenario", SCENARIO, "--controllers", "pd", "--seeds", "1",
            "--policy", str(run), "--decision-interval", "5", "--out", str(tmp_path / "c")]  # fmt: skip
    assert main(argv) == 2
    assert (
        "trained deciding every 10 control steps; --decision-interval 5" in capsys.readouterr().err
    )
    assert not (tmp_path / "c" / "results.json").exists()


@pytest.mark.slow
def test_load_errors_say_what_is_wrong_with_which_file(run, tmp_path):
    import zipfile

    text = tmp_path / "notes.zip"
    text.write_text("not a model")
    with pytest.raises(ValueError, match=r"notes\.zip is not a Stable-Baselines3 model: not a zip"):
        load_policy(text)
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("readme.txt", "a zip, but no model")
    with pytest.raises(
        ValueError,
        match=r"other\.zip is a zip archive but not a Stable-Baselines3 model \(no data / policy\.pth",
    ):
        load_policy(other)
    lone = tmp_path / "lone" / "model.zip"
    lone.parent.mkdir()
    shutil.copy(run / "model.zip", lone)
    with pytest.raises(
        FileNotFoundError,
        match=r"lone/model\.zip is an SB3 model, but config\.yaml is missing beside it",
    ):
        load_policy(lone)
    empty = tmp_path / "empty-run"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match=r"empty-run holds no model\.zip"):
        load_policy(empty)
    # a run whose meta.json and config.yaml disagree on the decision interval
    mixed = copy_run(run, tmp_path / "mixed")
    meta = json.loads((mixed / "meta.json").read_text())
    meta["decision_interval"] = 3
    (mixed / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(
        ValueError, match=r"meta\.json says decision_interval 3 but config\.yaml says 10"
    ):
        load_policy(mixed)


# ------------------------------------------------------------------------------ off-policy learners
def test_off_policy_defaults_bound_the_action_space():
    """SAC, TQC and CrossQ act in Box(-0.4, 0.4) (|u| <= 20) by default, PPO and TD3 (which
    the bound did not help) in the full range; switching algo resets the default, an explicit
    value stays (docs/experiments.md)."""
    for algo in ("sac", "tqc", "crossq"):
        assert TrainConfig(algo=algo).action_limit == 0.4, algo
    assert TrainConfig().action_limit == TrainConfig(algo="td3").action_limit == 1.0
    assert TrainConfig(algo="sac").updated(algo="ppo").action_limit == 1.0
    assert TrainConfig(algo="ppo", action_limit=0.5).updated(algo="sac").action_limit == 0.5
    with pytest.raises(ValueError, match="action_limit"):
        TrainConfig(algo="sac", action_limit=1.5)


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


@pytest.mark.slow
def test_a_run_written_before_action_limit_loads_with_the_full_range(tmp_path):
    """A run's config.yaml without ``action_limit`` (written before it existed) acted in
    Box(-1, 1): it loads so, whatever today's per-algorithm default is."""
    cfg = TrainConfig(algo="sac").to_dict()
    cfg.pop("action_limit")
    path = write_config(tmp_path / "config.yaml", **cfg)
    assert TrainConfig.from_run(path).action_limit == 1.0
    assert TrainConfig.from_yaml(path).action_limit == 0.4  # a --config file: the default
