"""Dependency direction (STYLE.md): mas_envs imports no SB3/torch/controllers/training;
controllers imports no torch/training; only training imports torch."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize(
    "module, forbidden",
    [
        ("mas_envs", ["torch", "stable_baselines3", "controllers", "training"]),
        ("controllers", ["torch", "stable_baselines3", "training"]),
    ],
)
def test_import_does_not_pull(module, forbidden):
    code = (
        f"import sys, {module}\n"
        f"bad = [m for m in {forbidden!r} if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"importing {module} pulled in {out.stdout.strip()}"
