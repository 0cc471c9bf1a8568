"""benchmarks/ab_inprocess.py: the earlier commit's packages are exported under new names
with every import rewritten, so both versions load side by side in one process."""

from __future__ import annotations

import importlib
import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _ab():
    spec = importlib.util.spec_from_file_location(
        "ab_inprocess", ROOT / "benchmarks" / "ab_inprocess.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_rename_leaves_other_names_alone():
    ab = _ab()
    src = (
        "from mas_envs.batched import x\nimport controllers\nmas_envs_extra = evaluation.rollout\n"
        "from training.evaluation import compare  # a training_run, my_training.x\n"
    )
    assert ab._IMPORT.sub(r"\1_ref", src) == (
        "from mas_envs_ref.batched import x\nimport controllers_ref\n"
        "mas_envs_extra = evaluation_ref.rollout\n"
        "from training_ref.evaluation import compare  # a training_run, my_training.x\n"
    )


def test_an_exported_commit_imports_beside_the_working_tree(tmp_path):
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True)  # fmt: skip
    if head.returncode != 0:  # not a git checkout (an sdist): nothing to export
        return
    ab = _ab()
    packages = ab._packages_at(head.stdout.strip())
    ev = ab.export(head.stdout.strip(), tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(f"{p}_ref" for p in packages)
    assert (tmp_path / ev.replace(".", "/") / "rollout.py").exists()
    for path in tmp_path.rglob("*.py"):  # no import of the working tree's packages is left
        text = path.read_text()
        for pkg in (*packages, "evaluation"):
            assert f"from {pkg}." not in text and f"import {pkg}\n" not in text, (path, pkg)
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import mas_envs_ref, mas_envs; "
        "assert mas_envs_ref.__file__.startswith(sys.argv[1]); "
        "assert not mas_envs.__file__.startswith(sys.argv[1]); "
        "assert mas_envs_ref.BatchedCore is not mas_envs.BatchedCore"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True, cwd=ROOT)
