"""Dependency direction (docs/design-choices.md, "Layout"): mas_envs (but its evaluation layer
and CLI) imports no SB3/torch/controllers/training; controllers imports no torch/training;
evaluation imports training only lazily; only training imports torch. Checked at import
time and, for lazy imports too, in the source."""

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


@pytest.mark.parametrize(
    "package, forbidden",
    [("mas_envs", ("controllers", "training")), ("controllers", ("training",))],
)
def test_no_source_file_imports_upwards(package, forbidden):
    """Not even a lazy import inside a function: the arrows only point down."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / package
    for path in root.rglob("*.py"):
        if _top_layer(path.relative_to(root.parent)):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in forbidden, f"{path}: imports {name}"


#: the layer of mas_envs above controllers (evaluation judges controllers; the CLI runs all)
TOP_LAYER = ("evaluation", "cli/main.py")


def _top_layer(rel) -> bool:
    return any(str(rel).startswith(p) for p in TOP_LAYER)


def test_evaluation_imports_no_torch_and_training_only_lazily():
    """Evaluating analytic controllers never imports torch or training; training is reached
    only from inside functions (to load a trained run)."""
    import ast
    from pathlib import Path

    code = (
        "import sys, evaluation.compare, evaluation.sweep, cli.main\n"
        "print(','.join(m for m in ('torch', 'training') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"evaluation pulled in {out.stdout.strip()}"
    root = Path(__file__).resolve().parents[1]
    for p in TOP_LAYER:
        for path in sorted((root / p).rglob("*.py")) if (root / p).is_dir() else [root / p]:
            tree = ast.parse(path.read_text())
            for node in tree.body:  # module level only: lazy imports inside functions are fine
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    names = (
                        [a.name for a in node.names]
                        if isinstance(node, ast.Import)
                        else [node.module or ""]
                    )
                    for name in names:
                        assert name.split(".")[0] not in ("training", "torch"), f"{path}: {name}"


def test_the_repository_stands_alone():
    """No docstring, doc or test points at files outside the repository (the shared spec,
    design or style notes the project started from): docs/ holds what they said."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    notes = "|".join(("DESIGN", "STYLE", "MODEL"))  # spelled apart: this file is scanned too
    outside = re.compile(r"\.\./shared|\.\./paper|\b(" + notes + r")\.md")
    for path in root.rglob("*"):
        if path.suffix not in (".py", ".md", ".yaml", ".sh", ".toml") or ".ci-venv" in str(path):
            continue
        for n, line in enumerate(path.read_text(errors="ignore").splitlines(), 1):
            assert not outside.search(line), f"{path.relative_to(root)}:{n}: {line.strip()}"


def test_no_module_of_mas_envs_pulls_in_training_code():
    """Every module of mas_envs (the VecEnv included), imported: still no torch, SB3's
    algorithms, controllers or training (the SB3 VecEnv base class is the one SB3 import)."""
    code = (
        "import importlib, pkgutil, sys, mas_envs\n"
        "for m in pkgutil.walk_packages(mas_envs.__path__, 'mas_envs.'):\n"
        "    if not m.name.startswith(('evaluation', 'cli.main')):\n"
        "        importlib.import_module(m.name)\n"
        "bad = [m for m in ('torch', 'controllers', 'training', 'stable_baselines3.ppo',"
        " 'stable_baselines3.sac') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"mas_envs modules pulled in {out.stdout.strip()}"
