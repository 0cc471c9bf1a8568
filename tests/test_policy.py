"""A trained run as a policy (training/policy.py): ``load_policy`` and every call form, the
learned policy in ``compare`` on the same metrics as the controllers, the held actions of
training replayed by evaluation, and the load errors naming the file and what is wrong."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from tests.conftest import QUICK, SCENARIO  # noqa: E402
from tests.helpers import copy_run, train_argv, write_config  # noqa: E402
from training.cli.main import main  # noqa: E402
from training.config import TrainConfig  # noqa: E402
from training.evaluation.rollout import rollout  # noqa: E402
from training.policy import load_policy  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# -------------------------------------------------------------------------- call forms, compare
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
    from training.evaluation.compare import METRICS

    for key, mkey in METRICS.items():
        got = np.array([float(v) for v in ctls["ppo:run"][key]["per_seed"]])
        np.testing.assert_array_equal(got, np.asarray(direct[mkey], float).reshape(-1), key)
    assert ctls["ppo:run"]["steady_state_error"] != ctls["zero"]["steady_state_error"]
    assert "ppo:run" in (out / "results.md").read_text()
    assert (out / "runs" / f"{SCENARIO}__ppo_run.npz").is_file()


# ---------------------------------------------------------------------------- decision interval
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


# ---------------------------------------------------------------------------------- load errors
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
