"""Assertions, action and reference helpers, training-run helpers and subprocess helpers shared
by several test modules."""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, SCENARIO


def assert_same_snapshot(s1: dict, s2: dict) -> None:
    """Two ``BatchedCore.snapshot()`` s are identical (arrays, generators, network buffers,
    the graphs in force)."""
    assert s1.keys() == s2.keys()
    for k in s1:
        if k == "rngs":
            assert [g.bit_generator.state for g in s1[k]] == [g.bit_generator.state for g in s2[k]]
        elif k in ("network", "graphs"):
            for nk, v in s1[k].items():
                if isinstance(v, np.ndarray):
                    np.testing.assert_array_equal(v, s2[k][nk], err_msg=nk)
                else:
                    assert v == s2[k][nk], nk
        else:
            np.testing.assert_array_equal(s1[k], s2[k], err_msg=k)


def mutate_arrays(tree) -> None:
    """Overwrite every array in observations / infos / state in place."""
    if isinstance(tree, dict):
        for v in tree.values():
            mutate_arrays(v)
    elif isinstance(tree, np.ndarray) and tree.size:
        tree[...] = 7.0


def needs(*modules: str) -> None:
    """Skip unless the client libraries are installed (the ``clients`` extra)."""
    for m in modules:
        pytest.importorskip(m, reason=f"{m} is not installed: pip install -e '.[clients]' (README)")


# ---- the paper's leader and simple actions on the parallel view
def leader(t):
    """The paper leader's (y_r, ẏ_r, ÿ_r) at time t: y_r = 0.5 cos(0.5 t)."""
    return np.array(
        [0.5 * math.cos(0.5 * t), -0.25 * math.sin(0.5 * t), -0.125 * math.cos(0.5 * t)]
    )


def const_actions(env, value):
    return {a: np.array([value], np.float32) for a in env.agents}


def pd_actions(env, obs, kp=5.0, kd=3.0):
    """A simple stabilising policy on the observation (keeps long rollouts bounded)."""
    lay = env.observation_layout
    out = {}
    for a in env.agents:
        o = obs[a]
        x = o[lay["x_measured"]]
        r = o[lay["ref"]]
        u = r[2] - kp * (x[0] - r[0]) - kd * (x[1] - r[1]) - 2.0 * x[0]
        out[a] = np.array([np.clip(u / 50.0, -1, 1)], np.float32)
    return out


# ---- training runs (the tests of training/: train, policy, residual, config)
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


def copy_run(run: Path, tmp_path: Path) -> Path:
    dst = tmp_path / run.name
    shutil.copytree(run, dst)
    return dst


def short_config(**changes):
    """A 512-step PPO :class:`training.config.TrainConfig` on two envs."""
    from training.config import TrainConfig

    return TrainConfig(
        algo="ppo", scenario=SCENARIO, timesteps=512, n_envs=2, seed=5, n_steps=32,
        batch_size=128, n_epochs=2, eval_freq=256, eval_seeds=1, checkpoint_freq=10_000,
    ).updated(**changes)  # fmt: skip


# ---- running the real CLI in a child process (tests of interrupts and resumes)
#: the CLI in a child process with Python's own SIGINT handler restored (a background job of a
#: non-interactive shell starts with SIGINT ignored, and the child would inherit that)
CHILD = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from training.cli.main import main; sys.exit(main(sys.argv[1:]))"
)


def tree(path: Path) -> dict[str, str]:
    """Relative file name -> sha256 of every file under ``path``."""
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def siblings(path: Path) -> list[str]:
    """Temporary directories a command left beside ``path``."""
    return sorted(p.name for p in path.parent.iterdir() if p.name.startswith(".mas-envs."))


def spawn(*argv: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-c", CHILD, *argv], cwd=kw.pop("cwd", ROOT), env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)  # fmt: skip


def wait_for(predicate, timeout: float = 120.0, proc: subprocess.Popen | None = None) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the command ended early ({proc.returncode}): {out}\n{err}")
        if time.monotonic() - t0 > timeout:
            pytest.fail("timed out waiting")
        time.sleep(0.05)


def run(*argv: str, cwd=ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", CHILD, *argv], cwd=cwd, env=env, text=True,
                          capture_output=True, timeout=600)  # fmt: skip


def one_line_error(proc: subprocess.CompletedProcess, pattern: str) -> None:
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert re.search(pattern, proc.stderr), proc.stderr
