"""Outputs that are written completely or not at all, and interrupts that lose nothing.

* :func:`atomic_dir` — a command writes its output directory into a temporary sibling that
  replaces the real one only when everything was written; a failing or interrupted run leaves
  the earlier results exactly as they were (like a database transaction, or a build tool that
  writes its artefact under a temporary name).
* :func:`atomic_write` — one file, written to a temporary name in the same directory and
  renamed over the target (``os.replace`` is atomic on POSIX).
* :func:`interrupts` — within it, SIGTERM is raised as ``KeyboardInterrupt`` like SIGINT, so
  one ``except KeyboardInterrupt`` cleans up after both.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path


def safe_name(name: str) -> str:
    """``name`` usable as a file name (letters, digits, ``-_.``; anything else ``_``)."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


def check_out_dir(out: str | Path, flag: str = "--out") -> Path:
    """``out`` as a path that can become a directory, or a ``ValueError`` naming it."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {out} is a file, not a directory")
    parent = next((p for p in [out, *out.parents] if p.exists()), Path("."))
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ValueError(f"{flag} {out}: cannot write under {parent}")
    return out


@contextlib.contextmanager
def atomic_dir(out: str | Path) -> Iterator[Path]:
    """Yield a fresh temporary directory beside ``out``; when the block completes it becomes
    ``out`` (replacing an earlier one), when it raises — an error, Ctrl-C — it is deleted and
    ``out`` is left untouched."""
    out = check_out_dir(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.replace(out, old / out.name)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path`` and rename it to ``path``; a
    crash or kill during ``write`` never leaves a truncated ``path``. The temporary name keeps
    ``path``'s suffixes (numpy and SB3 append their own otherwise)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{''.join(path.suffixes)}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


@contextlib.contextmanager
def interrupts() -> Iterator[None]:
    """SIGTERM raises ``KeyboardInterrupt`` inside the block (as SIGINT does)."""

    def _raise(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    try:
        previous = signal.signal(signal.SIGTERM, _raise)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
