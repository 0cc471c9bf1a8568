"""The one output rule (mas_envs/files.py): an ``--out`` directory is new, empty,
or an earlier output of the same command; anything else is refused with exit 2 and left
byte-for-byte unchanged. Every case runs the real command in a child process."""

from __future__ import annotations

import json
import os
import stat

import pytest

from mas_envs.files import MANIFEST, check_out_dir
from tests.helpers import one_line_error, run, tree

SHORT = ["--set", "duration=10.2"]  # the steady-state window starts at 10 s
COMMANDS = {
    "simulate": ["simulate", "--policy", "pd", *SHORT],
    "compare": [
        "compare",
        "--controllers",
        "pd",
        "--seeds",
        "1",
        "--no-figures",
        "--no-progress",
        *SHORT,
    ],  # fmt: skip
    "sweep": [
        "sweep",
        "--axis",
        "duration=10.2",
        "--controllers",
        "pd",
        "--seeds",
        "1",
        "--no-figures",
        "--no-progress",
    ],  # fmt: skip
    "train": ["train", "--timesteps", "64", "--n-envs", "1", "--no-progress"],
}


def user_folder(path):
    """A folder holding a user's files: the thesis and a sub-folder with a figure."""
    (path / "sub").mkdir(parents=True)
    (path / "thesis.tex").write_text("\\documentclass{article}")
    (path / "sub" / "fig.png").write_bytes(b"\x89PNG")
    return path


def leftovers(parent) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(".mas-envs."))


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_folder_of_user_files_is_refused_and_unchanged(tmp_path, command):
    p = user_folder(tmp_path / "p")
    before = tree(p)
    proc = run(*COMMANDS[command], "--out", str(p))
    one_line_error(proc, rf"--out .*p is not empty and is not an output of mas-envs {command}")
    assert tree(p) == before and sorted(os.listdir(p)) == ["sub", "thesis.tex"]
    assert leftovers(tmp_path) == []


def test_a_parent_of_the_working_directory_is_refused_and_the_tree_kept(tmp_path):
    inner = tmp_path / "parent" / "inner"
    inner.mkdir(parents=True)
    (inner / "notes.txt").write_text("mine")
    proc = run(*COMMANDS["simulate"], "--out", str(tmp_path / "parent"), cwd=inner)
    one_line_error(proc, r"is the working directory or holds it")
    assert (inner / "notes.txt").read_text() == "mine"


def test_out_dot_is_refused_cleanly_and_leaves_no_temporary_folder(tmp_path):
    (tmp_path / "mine.txt").write_text("x")
    for command in ("simulate", "compare"):
        proc = run(*COMMANDS[command], "--out", ".", cwd=tmp_path)
        one_line_error(proc, r"--out \. is the working directory")
    assert sorted(os.listdir(tmp_path)) == ["mine.txt"]
    assert leftovers(tmp_path.parent) == [] and leftovers(tmp_path) == []


@pytest.mark.parametrize("command", ["simulate", "compare"])
@pytest.mark.slow
def test_new_empty_and_own_outputs_are_written_and_replaced(tmp_path, command):
    out = tmp_path / "out"
    (tmp_path / "empty").mkdir()
    for target in (out, tmp_path / "empty"):
        assert run(*COMMANDS[command], "--out", str(target)).returncode == 0
        manifest = json.loads((target / MANIFEST).read_text())
        assert manifest["command"] == command and manifest["files"]
        assert sorted(manifest["files"]) == sorted(
            str(p.relative_to(target)) for p in target.rglob("*") if p.name != MANIFEST
        )
    # the umask decides the folder's permissions (mkdtemp alone gives 0700)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~_umask()
    # a re-run replaces its own earlier output
    first = tree(out)
    assert run(*COMMANDS[command], "--out", str(out)).returncode == 0
    assert tree(out).keys() == first.keys()
    # ... but not once a user has put a file into it
    (out / "my-notes.md").write_text("keep")
    before = tree(out)
    proc = run(*COMMANDS[command], "--out", str(out))
    one_line_error(proc, rf"holds 'my-notes.md', which mas-envs {command} did not write")
    assert tree(out) == before
    # nor may another command take it over
    other = "compare" if command == "simulate" else "simulate"
    one_line_error(run(*COMMANDS[other], "--out", str(out)),
                   rf"holds the output of mas-envs {command}, not of {other}")  # fmt: skip
    assert tree(out) == before and leftovers(tmp_path) == []


def test_a_name_over_the_os_limit_is_one_line(tmp_path):
    proc = run(*COMMANDS["compare"], "--out", str(tmp_path / ("x" * 300)))
    one_line_error(proc, r"is 300 bytes; a file name may have at most 255")
    assert os.listdir(tmp_path) == []


def test_check_out_dir_allows_the_longest_name(tmp_path):
    # the temporary folders have names of their own: a 255-byte --out name still works
    assert check_out_dir(tmp_path / ("y" * 255), "compare").name == "y" * 255


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
