"""Cold start: the README's ``mas-envs compare`` with an empty numba cache versus warm.

Runs the command (``--out`` a temporary directory) in a fresh process three times with
``NUMBA_CACHE_DIR`` pointed at a new empty directory: once cold (everything compiles and is
cached there), then twice warm (everything loads from that cache). Reports the wall times,
their ratio (target: cold <= 2x warm) and, with ``--split``, which compilations cost what:
the same command in-process with numba's compile events recorded (seconds per compiled
function, nested compilations counted in their caller too), and the wall time of the second
process that compiles the block kernel meanwhile (:mod:`mas_envs.core.side_compile`), timed
alone from another empty cache.

Every child runs in a process group of its own: when this script is interrupted (Ctrl-C) or
terminated (SIGTERM), the child and what it started (the second compiling process) are stopped
with it, instead of being left running.

Usage: ``python benchmarks/cold_start.py [--json PATH] [--split] [-- extra compare args]``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_RATIO = 2.0


def _run(cmd: list[str], env: dict, capture: bool = False) -> str:
    """Run ``cmd`` in a new process group and return its stdout (``capture``); if this process
    is interrupted or the child fails, stop the whole group (SIGTERM, then SIGKILL)."""
    out = subprocess.PIPE if capture else subprocess.DEVNULL
    proc = subprocess.Popen(cmd, env=env, stdout=out, text=True, start_new_session=True)
    try:
        stdout, _ = proc.communicate()
    except BaseException:
        for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, None)):
            try:
                os.killpg(proc.pid, sig)
                proc.wait(wait)
                break
            except subprocess.TimeoutExpired:
                continue
            except ProcessLookupError:
                break
        raise
    if proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, cmd)
    return stdout or ""


def timed_compare(cache_dir: str, out_dir: str, extra: list[str]) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    cmd = [sys.executable, "-m", "training.cli.main", "compare", "--out", out_dir, *extra]
    t0 = time.perf_counter()
    _run(cmd, env)
    return time.perf_counter() - t0


def compile_split(extra: list[str]) -> list[tuple[str, float]]:
    """(function, seconds) of every numba compilation of one in-process ``compare`` run
    (call this in a process whose NUMBA_CACHE_DIR is empty)."""
    from numba.core import event

    from training.evaluation.compare import compare

    class Listener(event.Listener):
        def __init__(self):
            self.open: dict[int, float] = {}
            self.done: dict[str, float] = {}

        def on_start(self, ev):
            self.open[id(ev.data["dispatcher"])] = time.perf_counter()

        def on_end(self, ev):
            d = ev.data["dispatcher"]
            t = time.perf_counter() - self.open.pop(id(d), time.perf_counter())
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
            self.done[name] = self.done.get(name, 0.0) + t

    lis = Listener()
    event.register("numba:compile", lis)
    with tempfile.TemporaryDirectory() as out:
        args = dict(out_dir=Path(out) / "c", progress=False, log=lambda s: None)
        compare(**args)
    return sorted(lis.done.items(), key=lambda kv: -kv[1])


def _terminated(signum, frame):
    raise SystemExit(128 + signum)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json")
    p.add_argument("--split", action="store_true", help="also list the compilations")
    p.add_argument("--inner-split", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("extra", nargs="*", help="extra arguments for mas-envs compare")
    args = p.parse_args(argv)
    signal.signal(signal.SIGTERM, _terminated)  # SIGTERM unwinds like Ctrl-C: children stopped
    if args.inner_split:  # the child process of --split (empty cache set by the parent)
        print(json.dumps(compile_split(args.extra)))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        cache = str(Path(tmp) / "numba-cache")
        cold = timed_compare(cache, str(Path(tmp) / "cold"), args.extra)
        warm = min(timed_compare(cache, str(Path(tmp) / f"warm{k}"), args.extra) for k in (1, 2))
        split, side_s = [], None
        if args.split:
            env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "split-cache"))
            cmd = [sys.executable, __file__, "--inner-split", *args.extra]
            split = json.loads(_run(cmd, env, capture=True).strip().splitlines()[-1])
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "side-cache")
            t0 = time.perf_counter()
            _run([sys.executable, "-m", "mas_envs.core.side_compile"], env)
            side_s = time.perf_counter() - t0
    ratio = cold / warm
    flag = "" if ratio <= TARGET_RATIO else "  (MISSED)"
    print(f"mas-envs compare: cold {cold:.1f} s, warm {warm:.1f} s, cold/warm {ratio:.2f} "
          f"(target <= {TARGET_RATIO:g}){flag}")  # fmt: skip
    for name, sec in split[:20]:
        print(f"  compile {sec:6.2f} s  {name}")
    if side_s is not None:
        print(f"  meanwhile, in a second process: the block kernel, {side_s:.1f} s wall")
    if args.json:
        from mas_envs.files import write_json

        write_json(args.json, {"benchmark": "cold_start", "command": "mas-envs compare", "cold_s": cold,
                       "warm_s": warm, "ratio": ratio, "target_ratio": TARGET_RATIO,
                       "compile_s": dict(split), "side_compile_s": side_s}, indent=2)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
