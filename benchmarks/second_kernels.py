"""Does a second code path of the core earn its keep? Each against the general path, in one run.

The rule (docs/performance.md): a second kernel stays only where it makes the measured case at
least :data:`THRESHOLD` times faster than the general path. Two are measured, each case's two
paths in the same process, in ``--rounds`` rounds (default 5) that alternate the order of the
two; the medians of each and their ratio (general over second: the second path's speed-up).
Both on ``paper-fault-attack``, with one numba thread (``NUMBA_NUM_THREADS=1``):

* ``env_by_env`` (E = 1): an env-by-env kernel (``mas_envs/core/kernel_small.py``, the path of
  a batch below its ``BLOCK_MIN_ENVS``) against the block kernel (that threshold set to 1 in
  this process), for the kernel call alone (``kernel``: ``BatchedCore._integrate``),
  ``BatchedCore.step`` (``step``), a decision held for 10 steps in one compiled pass
  (``held_one_pass``, whose kernel is the same one) and the PettingZoo ParallelEnv's ``step``
  (``parallel_env``). The core runs the block kernel at every batch size, so this part measures
  the packages at a commit ``REF`` that has the env-by-env kernel (``--small-ref REF``:
  exported under new names, :func:`ab_inprocess.export`), or a working tree that has it;
  without either it is skipped.
* ``held`` (E = 1, 16, 256): ``step_held(u, k=10)`` in one compiled
  pass (:mod:`mas_envs.core.held`) against the same hold step by step
  (``mas_envs.batched.holds_in_one_pass`` made to return False in this process), always on the
  working tree.

Every command is zero. Every path is compiled and called once before the timing; each trial
starts from a fresh reset, outside its time, and stays inside the episode (a trial in which an
env diverges or truncates, or a hold stops early, is an error).

Usage: ``NUMBA_NUM_THREADS=1 python benchmarks/second_kernels.py [--rounds N] [--small-ref REF]
[--json PATH]``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import ab_inprocess  # noqa: E402

#: the speed-up a second path must reach to be kept
THRESHOLD = 2.0
SCENARIO = "paper-fault-attack"
#: the batch sizes of the held rows, and the holds per trial at each
HELD = {1: 100, 16: 100, 256: 30}
HOLD_K = 10
#: control steps per trial of the E = 1 cases
STEPS = 1000


def _per_call_us(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def _commands(pkg, n_envs: int) -> np.ndarray:
    """The zero command: no env diverges within a trial (an open-loop command of ±0.3·u_max
    drives envs of this scenario to diverge within 250 steps, and a diverged env is frozen)."""
    return np.zeros((n_envs, pkg.make_scenario(SCENARIO).n_agents))


def _check(core) -> None:
    if core.diverged.any() or (core.steps >= core.scenario.max_steps).any():
        raise RuntimeError("an env diverged or truncated inside a trial: the timing is not valid")


def env_by_env_trials(pkg, name: str) -> dict:
    """``case -> trial(second: bool) -> µs per call`` of the E = 1 cases of package ``pkg``
    (imported as ``name``): ``second`` runs the env-by-env kernel, else the block kernel."""
    small = importlib.import_module(f"{name}.core.kernel_small")
    threshold = small.BLOCK_MIN_ENVS
    core = pkg.BatchedCore(pkg.make_scenario(SCENARIO), 1)
    env = pkg.parallel_env(SCENARIO)
    u = _commands(pkg, 1)
    zero = {a: np.zeros(1, np.float32) for a in env.possible_agents}

    def kernel():
        core.reset(seeds=0)
        t0, live = core.time, np.ones(1, bool)
        return _per_call_us(lambda: core._integrate(u, t0, live), STEPS)

    def step():
        core.reset(seeds=0)
        us = _per_call_us(lambda: core.step(u), STEPS)
        _check(core)
        return us

    def held():
        core.reset(seeds=0)
        us = _per_call_us(lambda: core.step_held(u, HOLD_K), STEPS // HOLD_K)
        _check(core)
        return us

    def parallel():
        env.reset(seed=0)
        us = _per_call_us(lambda: env.step(zero), STEPS)
        _check(env.core)
        return us

    def on_path(fn):
        def trial(second: bool) -> float:
            small.BLOCK_MIN_ENVS = threshold if second else 1
            try:
                return fn()
            finally:
                small.BLOCK_MIN_ENVS = threshold

        return trial

    cases = {"kernel": kernel, "step": step, "held_one_pass": held, "parallel_env": parallel}
    return {case: on_path(fn) for case, fn in cases.items()}


def held_trials(pkg) -> dict:
    """``E -> trial(second: bool) -> µs per held decision``: ``second`` the one-pass hold."""
    batched = importlib.import_module("mas_envs.batched")
    one_pass = batched.holds_in_one_pass

    def trial_at(n_envs: int, holds: int):
        core = pkg.BatchedCore(pkg.make_scenario(SCENARIO), n_envs)
        u = _commands(pkg, n_envs)
        seeds = list(range(n_envs))

        def trial(second):
            batched.holds_in_one_pass = one_pass if second else (lambda *a: False)
            try:
                core.reset(seeds=seeds)
                us = _per_call_us(lambda: core.step_held(u, HOLD_K), holds)
                _check(core)
                if not (core.steps == holds * HOLD_K).all():
                    raise RuntimeError("a hold stopped early: the timing is not valid")
                return us
            finally:
                batched.holds_in_one_pass = one_pass

        return trial

    return {str(n): trial_at(n, holds) for n, holds in HELD.items()}


def measure(trials: dict, rounds: int, labels: tuple[str, str]) -> dict:
    """Warm each case's two paths, then ``rounds`` rounds over every case, the two paths in
    alternating order; the medians, their ratio and the per-round ratios."""
    for trial in trials.values():
        trial(True), trial(False)
    times = {c: {True: [], False: []} for c in trials}
    for r in range(rounds):
        for case, trial in trials.items():
            for second in (True, False) if r % 2 == 0 else (False, True):
                times[case][second].append(trial(second))
    second, general = labels
    out = {}
    for case, t in times.items():
        a, b = float(np.median(t[True])), float(np.median(t[False]))
        out[case] = {f"{second}_us": a, f"{general}_us": b, "ratio": b / a,
                     "round_ratios": [y / x for x, y in zip(t[True], t[False])],
                     f"{second}_rounds_us": t[True], f"{general}_rounds_us": t[False]}  # fmt: skip
    return out


def _has_small(tree: Path) -> bool:
    return (tree / "mas_envs" / "core" / "kernel_small.py").exists()


def _commit(ref: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", ref], check=True,
                          capture_output=True, text=True).stdout.strip()  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--small-ref", metavar="REF",
                   help="measure the env-by-env kernel at this commit (default: the working tree)")  # fmt: skip
    p.add_argument("--json", metavar="PATH")
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    import mas_envs
    from mas_envs.files import write_json

    load = [os.getloadavg()[0]]
    modified = subprocess.run(["git", "-C", str(ROOT), "diff", "--quiet", "HEAD", "--", "mas_envs"],
                              capture_output=True).returncode != 0  # fmt: skip
    result = {"benchmark": "second_kernels", "scenario": SCENARIO, "threshold": THRESHOLD,
              "rounds": args.rounds, "commit": _commit("HEAD"), "mas_envs_modified": modified,
              "numba_threads": os.environ.get("NUMBA_NUM_THREADS")}  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="second-") as tmp:
        if args.small_ref:
            ab_inprocess.export(args.small_ref, Path(tmp))
            sys.path.insert(0, tmp)
            small_pkg, small_name = importlib.import_module("mas_envs_ref"), "mas_envs_ref"
            result["env_by_env_code"] = _commit(args.small_ref)
        elif _has_small(ROOT):
            small_pkg, small_name = mas_envs, "mas_envs"
            result["env_by_env_code"] = "working tree"
        else:
            small_pkg = None
        if small_pkg is not None:
            result["env_by_env"] = measure(env_by_env_trials(small_pkg, small_name), args.rounds,
                                           ("env_by_env", "block"))  # fmt: skip
        else:
            print("env_by_env: skipped (no env-by-env kernel here; pass --small-ref REF)")
        result["held"] = measure(held_trials(mas_envs), args.rounds, ("one_pass", "step_by_step"))
    load.append(os.getloadavg()[0])
    result["load_average_1min"] = load
    print(f"# medians of {args.rounds} interleaved rounds, µs per call; ratio = general / second "
          f"(keep at >= {THRESHOLD:g})")  # fmt: skip
    for case, r in result.get("env_by_env", {}).items():
        print(f"E = 1   {case:13s} env-by-env {r['env_by_env_us']:9.1f}  block "
              f"{r['block_us']:9.1f}  ratio {r['ratio']:5.2f}")  # fmt: skip
    for n, r in result["held"].items():
        print(f"E = {n:4s} held k = {HOLD_K}  one pass {r['one_pass_us']:9.1f}  step by step "
              f"{r['step_by_step_us']:9.1f}  ratio {r['ratio']:5.2f}")  # fmt: skip
    print(f"load average (1 min) before / after: {load[0]:.2f} / {load[1]:.2f}")
    if args.json:
        write_json(args.json, result, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
