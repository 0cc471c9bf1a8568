"""Nothing lost: bad input is rejected before any side effect, outputs are written completely
or not at all, and interrupts (real SIGINT / SIGTERM / SIGKILL sent to the real command in a
subprocess) leave earlier results intact and training resumable."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from tests.helpers import siblings, spawn, tree, wait_for
from training.cli.main import main
from training.evaluation.compare import compare


@pytest.fixture(scope="module")
def good_compare(tmp_path_factory) -> Path:
    """A finished comparison: the results every failing run below must leave alone."""
    out = tmp_path_factory.mktemp("cmp") / "results"
    compare(["paper-nominal"], ["pd"], 2, out, figures=False, progress=False,
            overrides={"duration": 12.0}, log=lambda s: None)  # fmt: skip
    return out


# ------------------------------------------------------------------------------ validate first
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seeds", "0"], r"seeds = 0 is not allowed"),
        (["--seeds", "-3"], r"seeds = -3 is not allowed"),
        (
            ["--controllers", "pd,adaptive-fuzy"],
            r"unknown controller 'adaptive-fuzy'; did you mean",
        ),
        (["--scenario", "paper-nominl"], r"unknown scenario 'paper-nominl'; did you mean"),
        (["--policy", "no/such/run"], r"policy no/such/run does not exist"),
        (["--decision-interval", "-1"], r"decision_interval = -1 is not allowed"),
    ],
)
def test_bad_compare_arguments_fail_before_touching_the_output(good_compare, capsys, argv, message):
    import re

    before = tree(good_compare)
    status = main(["compare", "--no-progress", "--out", str(good_compare), *argv])
    err = capsys.readouterr().err
    assert status == 2
    assert re.search(message, err), err
    assert err.count("\n") == 1 and "Traceback" not in err  # one clear line
    assert tree(good_compare) == before
    assert siblings(good_compare) == []


def test_compare_into_a_file_is_rejected(tmp_path, capsys):
    f = tmp_path / "results"
    f.write_text("keep me")
    assert main(["compare", "--out", str(f), "--seeds", "1"]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err
    assert f.read_text() == "keep me"


def test_bad_simulate_arguments_fail_before_running(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--policy", "pid", "--out", str(out)]) == 2
    assert "unknown controller 'pid'" in capsys.readouterr().err
    assert main(["simulate", "--seed", "-1", "--out", str(out)]) == 2
    assert "seed = -1 is not allowed" in capsys.readouterr().err
    assert not out.exists() and siblings(out) == []


def test_bad_train_arguments_fail_before_writing(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--decision-interval", "0", "--out", str(out)]) == 2
    assert "decision_interval = 0 is not allowed" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "nothing")]) == 2
    assert "cannot resume" in capsys.readouterr().err
    assert main(["train", "--config", str(tmp_path / "missing.yaml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "config file" in err and "missing.yaml does not exist" in err
    assert not out.exists()


# ------------------------------------------------------------------------------ interrupted compare
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.slow
def test_interrupted_compare_leaves_the_previous_output_untouched(good_compare, sig):
    before = tree(good_compare)
    proc = spawn("compare", "--scenario", "paper-fault-attack", "--scenario", "severe-fault",
                 "--seeds", "64", "--no-figures", "--no-progress", "--out", str(good_compare))  # fmt: skip
    # the command is computing once its temporary output directory exists
    wait_for(lambda: siblings(good_compare), proc=proc)
    time.sleep(1.0)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert "compare interrupted after" in out and "not finished:" in out
    assert f"{good_compare} was left unchanged" in out
    assert "Traceback" not in err
    assert tree(good_compare) == before
    assert siblings(good_compare) == []


# ------------------------------------------------------------------------------ interrupted training
TRAIN = ["train", "--algo", "ppo", "--scenario", "paper-fault-attack", "--n-envs", "2",
         "--timesteps", "10000000", "--seed", "0", "--no-progress"]  # fmt: skip


def _quick_config(tmp_path: Path) -> Path:
    cfg = tmp_path / "quick.yaml"
    cfg.write_text("n_steps: 32\nbatch_size: 128\nn_epochs: 1\neval_freq: 100000000\n"
                   "checkpoint_freq: 1000\n")  # fmt: skip
    return cfg


def _markers(run: Path) -> list[int]:
    return sorted(int(p.stem.split("_")[1]) for p in (run / "checkpoints").glob("ckpt_*.json"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.slow
def test_signal_during_train_saves_a_resumable_run(tmp_path, sig):
    run = tmp_path / "run"
    proc = spawn(*TRAIN, "--config", str(_quick_config(tmp_path)), "--out", str(run))
    wait_for(lambda: (run / "checkpoints").exists() and _markers(run), proc=proc)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, (out, err)
    assert "Traceback" not in err
    meta = json.loads((run / "meta.json").read_text())
    assert meta["interrupted"]["signal"] == sig.name and not meta["complete"]
    step = meta["interrupted"]["num_timesteps"]
    assert step >= _markers(run)[0]
    assert f"interrupted by {sig.name} at step {step}" in out and "--resume" in out
    for f in ("model.zip", "normalize.npz", "config.yaml"):
        assert (run / f).exists(), f
    # --resume continues from the saved step up to the new total
    target = step + 512
    assert main(["train", "--resume", str(run), "--timesteps", str(target), "--no-progress"]) == 0
    log = [json.loads(line) for line in (run / "train_log.jsonl").read_text().splitlines()]
    assert log[0]["stopped_by"] == sig.name and log[1]["from_timesteps"] == step
    meta = json.loads((run / "meta.json").read_text())
    assert meta["complete"] and meta["num_timesteps"] >= target


@pytest.mark.slow
def test_resume_after_sigkill_continues_from_the_newest_complete_checkpoint(tmp_path):
    run = tmp_path / "run"
    proc = spawn(*TRAIN, "--config", str(_quick_config(tmp_path)), "--out", str(run))
    wait_for(lambda: (run / "checkpoints").exists() and len(_markers(run)) >= 2, proc=proc)
    proc.kill()
    proc.communicate(timeout=60)
    assert not (run / "model.zip").exists()  # nothing saved at the end: only checkpoints
    newest = _markers(run)[-1]
    # a checkpoint being written when the kill came: files without a marker are never loaded
    (run / "checkpoints" / "ppo_99999999_steps.zip").write_bytes(b"PK\x03\x04 truncated")
    assert (
        main(["train", "--resume", str(run), "--timesteps", str(newest + 512), "--no-progress"])
        == 0
    )
    log = [json.loads(line) for line in (run / "train_log.jsonl").read_text().splitlines()]
    assert log[-1]["from_timesteps"] >= newest
    assert json.loads((run / "meta.json").read_text())["num_timesteps"] >= newest + 512
