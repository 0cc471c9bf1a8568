"""File helpers below every layer: outputs written completely or not at all, strict JSON, safe
names, and interrupts that lose nothing.

* :func:`check_out_dir` — the one rule for every ``--out``: new, empty, or an earlier output
  of the same command (recognised by the manifest it wrote, :data:`MANIFEST`); anything else
  is refused and left unchanged, so a command never deletes a file it did not write.
* :func:`atomic_dir` — a command writes its output directory into a temporary sibling that
  replaces the real one only when everything was written; a failing or interrupted run leaves
  the earlier results exactly as they were (like a database transaction, or a build tool that
  writes its artefact under a temporary name).
* :func:`atomic_write` — one file, written to a temporary name in the same directory and
  renamed over the target (``os.replace`` is atomic on POSIX).
* :func:`write_json` — strict JSON (non-finite numbers as the strings ``"inf"``, ``"-inf"``,
  ``"nan"``: :func:`strict_json`), written atomically; every JSON file of a command.
* :func:`safe_name` — any method or task name as a file name.
* :func:`interrupts` — within it, SIGTERM is raised as ``KeyboardInterrupt`` like SIGINT, so
  one ``except KeyboardInterrupt`` cleans up after both.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np


def safe_name(name: str) -> str:
    """``name`` usable as a file name (letters, digits, ``-_.``; anything else ``_``)."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


#: written into every output directory by the command that made it (``command``, ``files``)
MANIFEST = ".mas-envs-output.json"
#: OS limits on a path: one name, the whole path (bytes)
NAME_MAX, PATH_MAX = 255, 4095


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _entries(root: Path) -> list[str]:
    """Every file and folder under ``root``, relative, sorted (the manifest's ``files``)."""
    out = []
    for base, dirs, files in os.walk(root):
        rel = Path(base).relative_to(root)
        out += [str(rel / n) for n in dirs + files]
    return sorted(e for e in out if e != MANIFEST)


def read_manifest(out: Path) -> dict | None:
    """The manifest a mas-envs command left in ``out``, or None."""
    try:
        data = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("command"), str) else None


def write_manifest(out: Path, command: str, files: list[str] | None = None) -> None:
    """Mark ``out`` as ``command``'s output (``files``: every entry it wrote, when it replaces
    the directory whole)."""
    data = {"command": command} | ({"files": files} if files is not None else {})
    write_json(out / MANIFEST, data)


def check_path(path: str | Path, flag: str) -> Path:
    """``path`` within the OS limits (each name <= 255 bytes, the whole <= 4095), or a
    ``ValueError`` naming ``flag``."""
    text = os.fspath(path)
    if not text.strip():
        raise ValueError(f"{flag} is empty; give a folder name")
    if "\0" in text:
        raise ValueError(f"{flag} {text!r} contains a NUL byte")
    if len(os.fsencode(text)) > PATH_MAX:
        raise ValueError(
            f"{flag}: the path is {len(os.fsencode(text))} bytes; the limit is {PATH_MAX}"
        )
    for part in Path(text).parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise ValueError(
                f"{flag}: the name {part[:40]!r}… is {len(os.fsencode(part))} bytes; a file "
                f"name may have at most {NAME_MAX}"
            )
    return Path(text)


def check_out_dir(out: str | Path, command: str, flag: str = "--out", replace: bool = True) -> Path:
    """The one output rule: ``out`` is new, empty, or an earlier output of ``command`` (its
    manifest says so) — anything else is refused with a ``ValueError`` and left unchanged.

    ``replace`` (compare, simulate: the directory is replaced whole) also requires every entry
    of an earlier output to be one the command wrote (listed in its manifest), and refuses
    the working directory or a folder holding it. Commands that add files (sweep, train)
    write only their own names and never delete a folder.
    """
    out = check_path(out, flag)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {out} is a file, not a directory")
    real = Path(os.path.realpath(out))
    if replace and out.exists():
        cwd = Path.cwd().resolve()
        if real == cwd or real in cwd.parents:
            raise ValueError(
                f"{flag} {out} is the working directory or holds it; mas-envs {command} replaces "
                "its output folder whole — give a folder name, e.g. results/{command}"
            )
    if out.is_dir():
        try:
            entries = _entries(real)
        except OSError as exc:
            raise ValueError(f"{flag} {out}: cannot read it ({exc.strerror})") from exc
        manifest = read_manifest(real)
        if entries or manifest is not None:
            if manifest is None:
                raise ValueError(
                    f"{flag} {out} is not empty and is not an output of mas-envs {command} (it "
                    f"holds {entries[0]!r}); it is left unchanged — choose a new or empty folder"
                )
            if manifest["command"] != command:
                raise ValueError(
                    f"{flag} {out} holds the output of mas-envs {manifest['command']}, not of "
                    f"{command}; it is left unchanged — choose another folder"
                )
            listed = set(manifest.get("files") or ())
            extra = [e for e in entries if e not in listed]
            if replace and extra:
                raise ValueError(
                    f"{flag} {out} holds {extra[0]!r}, which mas-envs {command} did not write; "
                    "the folder is left unchanged — move that file or choose another folder"
                )
    parent = next((p for p in [real, *real.parents] if p.exists()), Path("/"))
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ValueError(f"{flag} {out}: cannot write under {parent}")
    return out


@contextlib.contextmanager
def atomic_dir(out: str | Path, command: str) -> Iterator[Path]:
    """Yield a fresh temporary directory beside ``out``; when the block completes it becomes
    ``out`` (replacing ``command``'s earlier output there, see :func:`check_out_dir`), when it
    raises — an error, Ctrl-C — it is deleted and ``out`` is left untouched. The directory
    gets the umask's permissions and a manifest of what it holds."""
    out = check_out_dir(out, command)
    real = Path(os.path.realpath(out))
    real.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".mas-envs.tmp-", dir=real.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        write_manifest(tmp, command, _entries(tmp))
        check_out_dir(out, command)  # unchanged since the start: still ours to replace
        if real.exists() and any(real.iterdir()):
            old = Path(tempfile.mkdtemp(prefix=".mas-envs.old-", dir=real.parent))
            os.replace(real, old / "out")
            try:
                os.replace(tmp, real)
            except BaseException:
                os.replace(old / "out", real)  # put the earlier output back
                os.rmdir(old)
                raise
            shutil.rmtree(old, ignore_errors=True)  # only what the manifest listed as ours
        else:
            os.replace(tmp, real)  # rename(2) replaces an empty directory
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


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


def strict_number(x: float) -> float | str:
    """``x``, or ``"inf"`` / ``"-inf"`` / ``"nan"`` when it is not finite (strict JSON)."""
    if math.isfinite(x):
        return float(x)
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def strict_json(x: Any) -> Any:
    """``x`` with every non-finite float as :func:`strict_number` writes it, numpy scalars as
    Python numbers and tuples as lists: what strict JSON can hold."""
    if isinstance(x, dict):
        return {k: strict_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [strict_json(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    return strict_number(x) if isinstance(x, float) else x


def json_text(data: Any, indent: int | None = 1, newline: bool = True) -> str:
    """``data`` as strict JSON text (:func:`strict_json`; a NaN that slipped through raises)."""
    return json.dumps(strict_json(data), indent=indent, allow_nan=False) + ("\n" if newline else "")


def write_json(path: str | Path, data: Any, indent: int | None = 1, newline: bool = True) -> Path:
    """:func:`json_text` of ``data`` written atomically to ``path``; returns ``path``."""
    return atomic_write(path, lambda p: p.write_text(json_text(data, indent, newline)))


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
