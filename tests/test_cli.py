"""One line for every bad input: the real ``mas-envs`` in a child process exits 2 with one
``mas-envs CMD: error: ...`` line (never a traceback) and writes nothing — for every case
listed when the rule was set, and for random argument strings (hypothesis); and in process, a
bad ``--decision-interval``."""

from __future__ import annotations

import contextlib
import io
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.helpers import one_line_error, run
from training.cli.main import main


@pytest.fixture
def files(tmp_path):
    (tmp_path / "self.yaml").write_text("base: self.yaml\n")
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    (tmp_path / "broken.yaml").write_text("name: x\nduration: [\n")
    (tmp_path / "folder.yaml").mkdir()
    (tmp_path / "string.yaml").write_text("base: paper-nominal\noverrides:\n  duration: '20'\n")
    (tmp_path / "binary.yaml").write_bytes(b"\xff\xfe\x00garbage")
    return tmp_path


CASES = [
    (["simulate", "--scenario", "broken.yaml"], r"scenario file broken.yaml is not valid YAML \(line 3, column 1"),
    (["simulate", "--set", "duration=["], r"--set 'duration=\[': the value is not valid YAML"),
    (["simulate", "--scenario", "self.yaml"], r"base: chain is a cycle \(self.yaml -> self.yaml\)"),
    (["compare", "--scenario", "a.yaml"], r"base: chain is a cycle \(a.yaml -> b.yaml -> a.yaml\)"),
    (["train", "--scenario", "a.yaml"], r"base: chain is a cycle"),
    (["simulate", "--scenario", "folder.yaml"], r"folder.yaml is a folder, not a YAML file"),
    (["simulate", "--scenario", "binary.yaml"], r"binary.yaml is not a text file"),
    (["simulate", "--scenario", "string.yaml"], r"duration must be a number, got '20' \(a string"),
    (["compare", "--seeds", "100000000000"], r"asks for 1,200,000,000,000 episodes; at most 10,000,000"),
    (["compare", "--seeds", "40000"], r"needs about .* GiB; the bound is 4 GiB"),
    (["sweep", "--axis", "faults.gain[0].value=0:1:100000000000", "--controllers", "pd"],
     r"N = 100,000,000,000 values; an axis has at most 100,000"),
    (["compare", "--set", "duration=5"], r"lasts 5 s, but the steady-state metrics are measured over t >= 10 s"),
    (["compare", "--policy", "tests.callable_policies:wrong_shape", "--controllers", "", "--seeds", "1"],
     r"returned shape \(1,\) at step 0"),
    (["simulate", "--set", "u_max=1e40"], r"u_max = 1e\+40 is out of range"),
    (["compare", "--bogus"], r"unrecognized arguments: --bogus \(see mas-envs --help\)"),
]  # fmt: skip


#: the first cases run by default; the rest with ``-m slow`` (each starts a child process)
QUICK_CASES = 4


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [pytest.param(a, p, id=" ".join(a)[:50], marks=() if i < QUICK_CASES else pytest.mark.slow)
     for i, (a, p) in enumerate(CASES)],
)  # fmt: skip
def test_each_bad_input_is_one_line_and_writes_nothing(files, argv, pattern):
    out = files / "out"
    proc = run(
        *argv,
        "--no-progress" if argv[0] in ("compare", "sweep") else "--out",
        *(["--out", str(out)] if argv[0] in ("compare", "sweep") else [str(out)]),
        cwd=files,
    )
    one_line_error(proc, pattern)
    assert not out.exists()
    assert not [p for p in os.listdir(files) if p.startswith(".mas-envs.")]


def test_a_second_train_into_the_same_directory_is_refused(tmp_path):
    from mas_envs.files import write_manifest
    from training.run_dir import RunError, run_lock

    (tmp_path / "run").mkdir()
    write_manifest(tmp_path / "run", "train")
    with run_lock(tmp_path / "run"):  # a training holds the directory (as train does)
        proc = run("train", "--out", str(tmp_path / "run"), "--timesteps", "64", "--no-progress")
    one_line_error(proc, r"is being written by another mas-envs train \(pid \d+\)")
    with run_lock(tmp_path / "run"), pytest.raises(RunError):
        with run_lock(tmp_path / "run"):
            pass


# ---------------------------------------------------------------------------- random arguments
WORDS = st.sampled_from([
    "simulate", "compare", "sweep", "train", "list", "--scenario", "--seeds", "--set", "--out",
    "--policy", "--controllers", "--axis", "--seed", "--timesteps", "--decision-interval",
    "--random-init", "--config", "paper-nominal", "dos", "x.yaml", "/", ".", "..", "-1", "0",
    "1e99", "duration=[", "duration=2", "faults.gain[0].value=0:1:3", "u_max=nan", "pd", "a,b",
    "no/such", "tests.callable_policies:nope", "\x00", "é" * 300, "base: x", "{", "]",
])  # fmt: skip
ARGV = st.lists(st.one_of(WORDS, st.text(max_size=12)), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(argv=ARGV)
def test_random_arguments_exit_0_or_2_with_one_line(tmp_path_factory, argv):
    """In-process for speed (the child-process cases are above); whatever runs is made small
    and writes under a temporary folder."""
    cwd = tmp_path_factory.mktemp("fuzz")
    argv = [a for a in argv if a not in ("train",)]  # a training run would take minutes
    if not argv or argv[0] not in ("simulate", "compare", "sweep", "list"):
        argv = ["simulate", *argv]
    if argv[0] in ("compare", "sweep"):
        argv = [*argv, "--seeds", "1", "--no-progress", "--no-figures", "--controllers", "pd"]
    argv = [*argv, "--set", "duration=0.02"] if argv[0] == "simulate" else argv
    if argv[0] == "compare":
        argv = [*argv, "--set", "duration=10.02"]
    err = io.StringIO()
    old = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                status = main(argv)
            except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
                status = exc.code
    finally:
        os.chdir(old)
    text = err.getvalue()
    assert status in (0, 2), (argv, status, text)
    assert "Traceback" not in text, (argv, text)
    if status == 2:
        assert text.count("\n") == 1, (argv, text)


def test_compare_cli_rejects_a_bad_decision_interval(tmp_path, capsys):
    from training.cli.main import main

    assert main(["compare", "--decision-interval", "0", "--out", str(tmp_path / "c")]) == 2
    assert "decision_interval = 0 is not allowed" in capsys.readouterr().err
