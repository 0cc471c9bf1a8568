"""Wall time of a dense robustness sweep, local and on Ray (``training.evaluation.sweep``).

The measured sweep (defaults): docs/robustness.md's first map,
``examples/scenarios/robust-loss-deception.yaml`` with random initial states, a 24 × 24 grid
(loss of effectiveness ``faults.gain[0].value`` 0.05…1 × sensor deception amplitude 0…0.5), 10
seeds per cell and 5 controllers — 28,800 episodes of 20 s (2000 control steps each). Targets on
this 2-core machine: local ≤ 90 s; Ray on the same machine (a local Ray with 2 CPUs, one
chunk per task) at most 15 % slower than local. The two backends' ``sweep.csv`` are compared
byte for byte.

Each backend writes into a fresh temporary directory (nothing under the repository is touched);
figures are off (the compute is what is measured). Kernels are compiled and Ray is started
before the clock runs (Ray's start-up is printed separately).

The local backend runs as ``mas-envs sweep`` does, one worker process per CPU
(``--workers 1``: in the benchmark's own process).

Usage: ``python benchmarks/sweep_throughput.py [--grid 24] [--seeds 10]
[--controllers a,b,...] [--backends local,ray] [--chunk-size 1024] [--workers W] [--json PATH]``.
The Ray rows need the ``ray`` extra (``pip install -e ".[ray]"``).
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time

TARGET_LOCAL_S = 90.0  # the project's target for this map on 2 cores
TARGET_RAY_SLOWDOWN = 1.15
CONTROLLERS = "adaptive-fuzzy,adaptive-fuzzy-nussbaum,smc-paper,conventional,pd"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", type=int, default=24, help="values per axis (default 24)")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--controllers", default=CONTROLLERS)
    p.add_argument("--backends", default="local,ray")
    p.add_argument("--chunk-size", type=int, default=1024)
    p.add_argument("--workers", type=int, default=None,
                   help="local processes (default: as mas-envs sweep, one per CPU)")  # fmt: skip
    p.add_argument("--json", default=None)
    args = p.parse_args()

    from training.evaluation.sweep import sweep

    n = args.grid
    axes = [f"faults.gain[0].value=0.05:1:{n}", f"attacks.sensor[0].amplitude=0:0.5:{n}"]
    ctls = [c for c in args.controllers.split(",") if c]
    backends = [b for b in args.backends.split(",") if b]
    unknown = [b for b in backends if b not in ("local", "ray")]
    if unknown:
        p.error(f"unknown backend(s) {unknown}; allowed: local, ray")
    if "ray" in backends:  # checked before the local sweep runs, not after it
        try:
            import ray  # noqa: F401
        except ImportError:
            print('ray does not import: the Ray row is skipped (pip install -e ".[ray]")')
            backends.remove("ray")
    scenario = os.path.join(os.path.dirname(__file__), "..", "examples", "scenarios",
                            "robust-loss-deception.yaml")  # fmt: skip
    common = dict(scenario=scenario, axes=axes, controllers=ctls, seeds=args.seeds,
                  random_init=True, chunk_size=args.chunk_size, figures=False, progress=False,
                  log=lambda s: None)  # fmt: skip
    episodes = n * n * args.seeds * len(ctls)
    root = tempfile.mkdtemp(prefix="sweep-bench-")
    rows, csvs = [], {}
    try:
        # compile / load every kernel once, outside the clock
        sweep(**{**common, "axes": ["faults.gain[0].value=0.5:1:2"], "seeds": 1,
                 "out_dir": os.path.join(root, "warm")})  # fmt: skip
        for backend in backends:
            extra = {}
            if backend == "ray":
                import ray

                t0 = time.perf_counter()
                ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
                sweep(**{**common, "axes": ["faults.gain[0].value=0.5:1:2"], "seeds": 1,
                         "backend": "ray", "out_dir": os.path.join(root, "warm-ray")})  # fmt: skip
                extra["ray_start_s"] = round(time.perf_counter() - t0, 2)
            out = os.path.join(root, backend)
            if backend == "local":
                extra["workers"] = args.workers or "one per CPU"
            t0 = time.perf_counter()
            sweep(**common, backend=backend, out_dir=out,
                  workers=args.workers if backend == "local" else 1)  # fmt: skip
            wall = time.perf_counter() - t0
            with open(os.path.join(out, "sweep.csv"), "rb") as f:
                csvs[backend] = f.read()
            rows.append({"backend": backend, "episodes": episodes, "wall_s": round(wall, 1),
                         "episodes_per_s": round(episodes / wall, 1),
                         "agent_steps_per_s": round(episodes * 2000 * 4 / wall), **extra})  # fmt: skip
            print(f"{backend:6s} {episodes} episodes in {wall:7.1f} s "
                  f"({episodes / wall:6.1f} episodes/s)", flush=True)  # fmt: skip
    finally:
        shutil.rmtree(root, ignore_errors=True)

    local = next((r for r in rows if r["backend"] == "local"), None)
    ray_row = next((r for r in rows if r["backend"] == "ray"), None)
    result = {
        "benchmark": "sweep_throughput",
        "grid": [n, n], "seeds": args.seeds, "controllers": ctls, "episodes": episodes,
        "chunk_size": args.chunk_size, "cpus": os.cpu_count(), "python": platform.python_version(),
        "rows": rows,
        "target_local_s": TARGET_LOCAL_S, "target_ray_slowdown": TARGET_RAY_SLOWDOWN,
    }  # fmt: skip
    print()
    print("| backend | episodes | wall (s) | episodes/s | target | met |")
    print("|---|---|---|---|---|---|")
    if local:
        met = local["wall_s"] <= TARGET_LOCAL_S
        result["local_met"] = met
        print(f"| local | {episodes} | {local['wall_s']} | {local['episodes_per_s']} | "
              f"≤ {TARGET_LOCAL_S:g} s | {'yes' if met else 'no'} |")  # fmt: skip
    if ray_row:
        ratio = ray_row["wall_s"] / local["wall_s"] if local else float("nan")
        met = ratio <= TARGET_RAY_SLOWDOWN
        result.update(ray_over_local=round(ratio, 3), ray_met=met,
                      identical=csvs.get("ray") == csvs.get("local"))  # fmt: skip
        print(f"| ray | {episodes} | {ray_row['wall_s']} | {ray_row['episodes_per_s']} | "
              f"≤ {TARGET_RAY_SLOWDOWN:.2f} × local | {'yes' if met else 'no'} "
              f"({ratio:.2f} ×) |")  # fmt: skip
        print(f"\nray sweep.csv identical to local: {result['identical']}")
    if args.json:
        from mas_envs.files import write_json

        write_json(args.json, result, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
