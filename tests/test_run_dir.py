"""Loading a run never runs code from it (training/run_dir.py): a model.zip whose ``data``
carries a cloudpickle payload, a ``policy.pth`` that is a pickle program, a
``vecnormalize.pkl`` left in the run — evaluated with the real ``mas-envs compare`` in a
child process, and resumed with ``mas-envs train --resume``; the payload never runs."""

from __future__ import annotations

import base64
import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import EXAMPLE_RUN
from tests.helpers import one_line_error, run


class Payload:
    """Unpickling this writes ``marker`` (what an attacker's code would do)."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').write('ran')",))


def rewrite_zip(path: Path, changes: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    entries.update(changes)
    with zipfile.ZipFile(path, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)


def crafted_data(run: Path, marker: Path) -> bytes:
    """The archive's ``data`` with every serialized entry replaced by the payload."""
    import cloudpickle

    with zipfile.ZipFile(run / "model.zip") as z:
        data = json.loads(z.read("data"))
    blob = base64.b64encode(cloudpickle.dumps(Payload(marker))).decode()
    for value in data.values():
        if isinstance(value, dict) and ":serialized:" in value:
            value[":serialized:"] = blob
    return json.dumps(data).encode()


@pytest.fixture
def crafted(tmp_path) -> tuple[Path, Path]:
    run_dir = tmp_path / "evil-run"
    shutil.copytree(EXAMPLE_RUN, run_dir)
    marker = tmp_path / "PWNED"
    rewrite_zip(run_dir / "model.zip", {"data": crafted_data(run_dir, marker)})
    return run_dir, marker


def test_the_crafted_archive_would_run_code_under_sb3_load(crafted):
    """The threat is real: SB3's own loader runs the payload (this test would pass vacuously
    otherwise)."""
    from stable_baselines3 import PPO

    run_dir, marker = crafted
    try:
        PPO.load(run_dir / "model.zip", device="cpu")
    except Exception:
        pass  # the payload returns None where a class was expected
    assert marker.exists()


@pytest.mark.slow
def test_compare_evaluates_a_crafted_run_without_running_it(crafted, tmp_path):
    run_dir, marker = crafted
    proc = run("compare", "--controllers", "", "--policy", str(run_dir), "--scenario",
               "paper-fault-attack", "--seeds", "1", "--no-figures", "--no-progress",
               "--out", str(tmp_path / "cmp"))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert not marker.exists()
    res = json.loads((tmp_path / "cmp" / "results.json").read_text())
    sse = res["scenarios"]["paper-fault-attack"]["controllers"]["ppo:evil-run"]
    assert np.isfinite(sse["steady_state_error"]["mean"])


def test_the_safe_loader_acts_exactly_as_sb3_load():
    """Same weights, same actions: the model rebuilt from config.yaml is SB3's model."""
    from stable_baselines3 import PPO

    from training import load_policy

    pol = load_policy(EXAMPLE_RUN)
    ref = PPO.load(EXAMPLE_RUN / "model.zip", device="cpu")  # the committed run is trusted
    obs = np.random.default_rng(0).normal(size=(64, pol.model.observation_space.shape[0]))
    a, _ = pol.model.predict(obs.astype(np.float32), deterministic=True)
    b, _ = ref.predict(obs.astype(np.float32), deterministic=True)
    np.testing.assert_array_equal(a, b)
    assert pol.model.num_timesteps == ref.num_timesteps


@pytest.mark.slow
def test_a_pickle_program_as_weights_is_refused(tmp_path):
    import torch

    run_dir = tmp_path / "evil-weights"
    shutil.copytree(EXAMPLE_RUN, run_dir)
    marker = tmp_path / "PWNED"
    buf = io.BytesIO()
    torch.save(Payload(marker), buf)
    rewrite_zip(run_dir / "model.zip", {"policy.pth": buf.getvalue()})
    proc = run("compare", "--controllers", "", "--policy", str(run_dir), "--seeds", "1",
               "--no-figures", "--no-progress", "--out", str(tmp_path / "cmp"))  # fmt: skip
    one_line_error(proc, r"its weights could not be read safely \(weights_only\)")
    assert not marker.exists() and not (tmp_path / "cmp").exists()


@pytest.mark.slow
def test_a_run_of_the_previous_format_evaluates_but_does_not_resume(tmp_path):
    run_dir = tmp_path / "old"
    shutil.copytree(EXAMPLE_RUN, run_dir)
    assert json.loads((run_dir / "meta.json").read_text())["format"] == "mas-envs-run/2"
    marker = tmp_path / "PWNED"
    import pickle

    (run_dir / "vecnormalize.pkl").write_bytes(pickle.dumps(Payload(marker)))
    proc = run("train", "--resume", str(run_dir), "--timesteps", "10000000", "--no-progress")
    one_line_error(
        proc, r"cannot resume .*run format 'mas-envs-run/2' is not 'mas-envs-run/3'.*never loaded"
    )
    assert not marker.exists()
