"""Side by side in one process: the working tree against an earlier commit, interleaved.

These 2-core VMs move ±40 % from one minute to the next, so two runs of a benchmark at
different moments do not compare code. This script puts both versions in one process: it
exports ``mas_envs``, ``controllers`` and ``training`` at ``REF`` (``git archive``; a commit
whose evaluation layer is the top-level ``evaluation`` package exports that instead of
``training``) into a temporary directory under new names (``mas_envs_ref`` …, every import
rewritten), compiles
both, then runs short trials of each case alternately, old then new, and reports the best of
each and their ratio. A busy moment slows one trial of each version, not all of one.

Cases (``paper-fault-attack``): ``parallel`` / ``lean`` the ParallelEnv step with full / lean
infos; ``core1`` / ``core8`` / ``core1024`` ``BatchedCore.step`` at E = 1 / 8 / 1024;
``held8`` / ``held32`` a decision held for 10 steps at E = 8 / 32; ``paper`` a rollout of
``adaptive-fuzzy`` in the paper's setting (one env, Δ = h = 1 ms, 2 s); ``batch`` a rollout
of ``adaptive-fuzzy`` over 1024 seeds (2 s, no estimates recorded), ``batch20`` the same over
20 s (``controller_throughput.py``'s case), ``chunk`` a sweep chunk's work (1024 episodes of
20 s across the gain fault's amplitude: ``training.evaluation.chunks.run_chunk``).

Usage: ``python benchmarks/ab_inprocess.py REF [--rounds N] [--cases a,b,…] [--cpu] [--json PATH]``
(the first run compiles the old version's kernels into its temporary copy: about a minute).
"""

from __future__ import annotations

import argparse
import importlib
import io
import json
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mas_envs", "controllers", "training")
#: the evaluation layer's package in the working tree
EVALUATION = "training.evaluation"
#: the names rewritten in an exported tree (``evaluation``: commits with a top-level package)
_IMPORT = re.compile(r"(?<![\w.])(mas_envs|controllers|training|evaluation)\b(?!_)")


def _packages_at(ref: str) -> tuple[str, ...]:
    top = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", ref], check=True,
                         capture_output=True, text=True).stdout.split()  # fmt: skip
    return ("mas_envs", "controllers", "evaluation") if "evaluation" in top else PACKAGES


def export(ref: str, dest: Path) -> str:
    """The packages at ``ref`` into ``dest`` as ``<name>_ref``, every reference renamed;
    returns the exported evaluation layer's package name (``evaluation_ref`` or
    ``training_ref.evaluation``)."""
    packages = _packages_at(ref)
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", ref, *packages], check=True,
                         capture_output=True).stdout  # fmt: skip
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        for m in t.getmembers():
            if not m.isfile():
                continue
            top, _, rest = m.name.partition("/")
            path = dest / f"{top}_ref" / rest
            path.parent.mkdir(parents=True, exist_ok=True)
            data = t.extractfile(m).read()
            if path.suffix == ".py":
                data = _IMPORT.sub(r"\1_ref", data.decode()).encode()
            path.write_bytes(data)
    return "evaluation_ref" if "evaluation" in packages else "training_ref.evaluation"


#: the clock of a trial: wall time, or the process's CPU time with ``--cpu`` (every thread's;
#: with ``NUMBA_NUM_THREADS=1`` a neighbour's load then only slows it through the caches)
CLOCK = [time.perf_counter]


def _timer(fn, n):
    def trial():
        clock = CLOCK[0]
        t0 = clock()
        for _ in range(n):
            fn()
        return (clock() - t0) / n * 1e6

    return trial


def parallel_case(pkg, lean):
    env = pkg.parallel_env("paper-fault-attack", lean_info=lean)
    env.reset(seed=0)
    acts = {a: np.array([0.01], np.float32) for a in env.agents}

    def step():
        env.step(acts)
        if not env.agents:
            env.reset()

    return _timer(step, 200)


def core_case(pkg, n_envs, k):
    core = pkg.BatchedCore(pkg.make_scenario("paper-fault-attack"), n_envs)
    core.reset(seeds=list(range(n_envs)))
    u = np.full((n_envs, 4), 0.5)
    seeds = list(range(n_envs))

    def step():
        core.step_held(u, k)
        if core.steps[0] > 1700:
            core.reset(seeds=seeds)

    return _timer(step, max(5, 200 // (k * max(1, n_envs // 64))))


def rollout_case(rollout, pkg, n_envs, **over):
    sc = pkg.make_scenario("paper-fault-attack", **{"duration": 2.0, **over})
    steps = sc.max_steps

    def run():
        rollout("adaptive-fuzzy", sc, list(range(n_envs)), record_estimates=n_envs == 1)

    return lambda: _timer(run, 1)() / steps  # µs per control step


def chunk_case(ev, n_envs):
    """One sweep chunk (``training.evaluation.chunks.run_chunk``): ``n_envs`` episodes of
    ``adaptive-fuzzy`` on ``paper-fault-attack`` (20 s) across its gain fault's amplitude,
    outputs and inputs recorded, then the §7 metrics of each."""
    chunks, grid = (importlib.import_module(f"{ev}.{m}") for m in ("chunks", "grid"))
    methods = importlib.import_module(f"{ev}.methods").resolve(["adaptive-fuzzy"], [])
    g = grid.Grid("paper-fault-attack", [grid.Axis.parse("faults.gain[0].amplitude=0:0.5:32")])
    seeds = list(range(n_envs // g.n_cells))
    (chunk,) = chunks.plan(g, 1, seeds, n_envs)
    thr = chunks.Thresholds()
    steps = g.scenario(0).max_steps
    return lambda: _timer(lambda: chunks.run_chunk(g, chunk, methods[0], thr), 1)() / steps


def cases(pkg, rollout, ev=EVALUATION):
    return {
        "parallel": lambda: parallel_case(pkg, False),
        "lean": lambda: parallel_case(pkg, True),
        "core1": lambda: core_case(pkg, 1, 1),
        "core8": lambda: core_case(pkg, 8, 1),
        "core1024": lambda: core_case(pkg, 1024, 1),
        "held8": lambda: core_case(pkg, 8, 10),
        "held32": lambda: core_case(pkg, 32, 10),
        "paper": lambda: rollout_case(
            rollout, pkg, 1, control_dt=0.001, sim_dt=0.001, integrator="rk4"
        ),
        "batch": lambda: rollout_case(rollout, pkg, 1024),
        "batch20": lambda: rollout_case(rollout, pkg, 1024, duration=20.0),
        "chunk": lambda: chunk_case(ev, 1024),
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ref", help="the commit to compare the working tree with")
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--cases", default=",".join(cases(None, None)))
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--cpu", action="store_true", help="time CPU (process_time), not wall")
    args = ap.parse_args(argv)
    if args.cpu:
        CLOCK[0] = time.process_time
    names = args.cases.split(",")
    with tempfile.TemporaryDirectory(prefix="ab-") as tmp:
        old_ev = export(args.ref, Path(tmp))
        sys.path.insert(0, tmp)
        sys.path.insert(0, str(ROOT))
        old_pkg, new_pkg = (
            importlib.import_module("mas_envs_ref"),
            importlib.import_module("mas_envs"),
        )
        old_ro = importlib.import_module(f"{old_ev}.rollout").rollout
        new_ro = importlib.import_module(f"{EVALUATION}.rollout").rollout
        old_cases, new_cases = cases(old_pkg, old_ro, old_ev), cases(new_pkg, new_ro)
        trials = {n: (old_cases[n](), new_cases[n]()) for n in names}
        for f_old, f_new in trials.values():  # compile and warm both
            f_old(), f_new()
        best = {n: [np.inf, np.inf] for n in names}
        for _ in range(args.rounds):
            for n, (f_old, f_new) in trials.items():
                best[n][0] = min(best[n][0], f_old())
                best[n][1] = min(best[n][1], f_new())
    print(f"# {args.ref} against the working tree, best of {args.rounds} interleaved trials")
    print(f"{'case':10s} {'ref µs':>10s} {'new µs':>10s} {'new/ref':>8s}")
    for n, (o, w) in best.items():
        print(f"{n:10s} {o:10.1f} {w:10.1f} {w / o:8.3f}")
    result = {"ref": args.ref, "rounds": args.rounds,
              "us": {n: {"ref": o, "new": w, "ratio": w / o} for n, (o, w) in best.items()}}  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
