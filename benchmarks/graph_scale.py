"""Graph mode at scale: core agent-steps/s against N, sparse links, and peak memory.

Every row steps a :class:`~mas_envs.batched.BatchedCore` on ``paper-fault-attack`` (the paper's
faults and deception, random start states) with a zero command, so that no env diverges or
resets more than another; the figure is the best of ``--repeats`` timed blocks of ``--steps``
control steps after a warm-up, in one process, so the ratios are taken side by side:

* ``global`` mode and ``graph`` mode on a ring (``local`` observation layout) for N = 4 … 1024
  at E = 256 (the per-agent cost as N grows);
* the pair of the speed target: N = 1024 × E = 8 against N = 4 × E = 2048 (the same 8192
  followers), graph mode on a ring;
* the ``dense`` layout (one observation slot per follower) beside ``local`` at N = 64.

``--memory`` adds N = 4096 × E = 4 (graph mode, ring, local layout), built and stepped in a
fresh subprocess whose peak resident memory (``ru_maxrss``) is reported.

The parallel kernels of large batches (E = 2048) lose most of their speed when another process
holds one of the two cores (measured: 0.5 M agent-steps/s against 4.9 M with one thread), in
global and graph mode alike; on a shared machine run with ``NUMBA_NUM_THREADS=1`` so that
both sides of a ratio run the same serial kernels (the JSON records the thread count).

Usage: ``python benchmarks/graph_scale.py [--steps 200] [--repeats 3] [--memory] [--json F]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import mas_envs
from mas_envs.batched import BatchedCore


def scenario(n: int, mode: str, layout: str = "local"):
    graph = {"mode": mode} if mode == "global" else {"mode": mode, "topology": "ring",
                                                     "observation": layout}  # fmt: skip
    return mas_envs.make_scenario("paper-fault-attack", n_agents=n, random_init=True, graph=graph)


def agent_steps_per_s(n: int, n_envs: int, mode: str, layout: str, steps: int, repeats: int):
    core = BatchedCore(scenario(n, mode, layout), n_envs)
    core.reset(seeds=0)
    u = np.zeros((n_envs, n))
    for _ in range(5):  # warm-up (compilation)
        core.step(u)
    best = np.inf
    for _ in range(repeats):
        core.reset(seeds=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            core.step(u)
        best = min(best, time.perf_counter() - t0)
    return n_envs * n * steps / best


def peak_memory(n: int, n_envs: int, steps: int) -> dict:
    """Build and step N × E in a fresh process: its peak resident memory (MB) and speed."""
    here = str(Path(__file__).resolve().parent)
    code = (
        f"import resource, json, sys; sys.path.insert(0, {here!r})\n"
        "import graph_scale as g\n"
        f"r = g.agent_steps_per_s({n}, {n_envs}, 'graph', 'local', {steps}, 1)\n"
        "print(json.dumps({'agent_steps_per_s': r, 'peak_mb': "
        "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--memory", action="store_true", help="also N = 4096 × E = 4 in a subprocess")
    p.add_argument("--json", default=None, help="write the rows here")
    args = p.parse_args(argv)
    rows = []

    def row(n, n_envs, mode, layout="local"):
        r = agent_steps_per_s(n, n_envs, mode, layout, args.steps, args.repeats)
        rows.append({"n_agents": n, "n_envs": n_envs, "mode": mode,
                     "layout": layout if mode == "graph" else None, "agent_steps_per_s": r})  # fmt: skip
        print(
            f"N = {n:5d}  E = {n_envs:5d}  {mode:6s}  {rows[-1]['layout'] or '':5s}  "
            f"{r / 1e6:7.2f} M agent-steps/s",
            flush=True,
        )
        return r

    for n in (4, 16, 64, 256, 1024):
        row(n, 256, "global")
        row(n, 256, "graph")
    small = row(4, 2048, "graph")
    large = row(1024, 8, "graph")
    ratio = large / small
    print(f"N = 1024 × E = 8 against N = 4 × E = 2048 (graph, ring): {ratio:.2f}")
    dense = row(64, 64, "graph", "dense")
    local = row(64, 64, "graph", "local")
    print(f"N = 64 × E = 64: local / dense = {local / dense:.2f}")
    import os

    import numba

    result = {"rows": rows, "ratio_1024x8_over_4x2048": ratio, "local_over_dense_64": local / dense,
              "steps": args.steps, "repeats": args.repeats,
              "numba_threads": numba.config.NUMBA_NUM_THREADS,
              "load_average_1min_at_end": os.getloadavg()[0]}  # fmt: skip
    if args.memory:
        mem = peak_memory(4096, 4, 50)
        result["n4096_e4"] = mem
        print(
            f"N = 4096 × E = 4 (graph, ring, local): peak {mem['peak_mb']:.0f} MB, "
            f"{mem['agent_steps_per_s'] / 1e6:.2f} M agent-steps/s"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
