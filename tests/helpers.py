"""Assertions and subprocess helpers shared by several test modules."""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT


def assert_same_snapshot(s1: dict, s2: dict) -> None:
    """Two ``BatchedCore.snapshot()`` s are identical (arrays, generators, network buffers)."""
    assert s1.keys() == s2.keys()
    for k in s1:
        if k == "rngs":
            assert [g.bit_generator.state for g in s1[k]] == [g.bit_generator.state for g in s2[k]]
        elif k == "network":
            for nk, v in s1[k].items():
                if isinstance(v, np.ndarray):
                    np.testing.assert_array_equal(v, s2[k][nk], err_msg=nk)
                else:
                    assert v == s2[k][nk], nk
        else:
            np.testing.assert_array_equal(s1[k], s2[k], err_msg=k)


# ---- running the real CLI in a child process (tests of interrupts and resumes)
#: the CLI in a child process with Python's own SIGINT handler restored (a background job of a
#: non-interactive shell starts with SIGINT ignored, and the child would inherit that)
CHILD = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from cli.main import main; sys.exit(main(sys.argv[1:]))"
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
