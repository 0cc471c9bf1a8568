"""Closed-loop throughput of the analytic controllers (``training.evaluation.rollout.rollout``).

Measured (wall seconds, compiled kernels already cached / warmed up):

1. ``paper``: the paper's own setting, one env at ``control_dt = sim_dt = 0.001`` (20 000
   control steps): ``rollout(name, make_scenario("paper-fault-attack", control_dt=0.001, sim_dt=0.001),
   [0], record_estimates=False)``. Target <= 1 s for adaptive-fuzzy.
2. ``batch``: 1024 seeds batched at the default 0.01 s (2000 steps):
   ``rollout(name, "paper-fault-attack", 1024, record_estimates=False)``. Target <= 3 s.

Each is also run with the ``zero`` controller, whose time is the env-only share (the env
core plus the rollout loop; a controller can only add to it); ``controller`` = total − env.
``--cold`` additionally measures the numba compile time of the controller kernels from an
empty cache (a child process with ``NUMBA_CACHE_DIR`` set to a fresh temporary directory,
so nothing on disk is touched).

Each figure is the best of ``--repeat`` runs (default 3 for ``paper``, 1 for ``batch``).

Usage: ``python benchmarks/controller_throughput.py [--quick] [--seeds N] [--repeat N]
[--controllers adaptive-fuzzy,smc-paper] [--cold] [--omp-passive] [--json PATH]``.
``--omp-passive`` sets ``OMP_WAIT_POLICY=passive`` before numba loads (numba's OpenMP
threading layer otherwise spins its worker threads between parallel regions, which on a
machine with busy cores makes every parallel kernel launch wait for a scheduler slice).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

TARGET_PAPER_S = 1.0
TARGET_BATCH_S = 3.0  # the project's target: 1024 seeds x 20 s of adaptive-fuzzy


def _rollout_seconds(policy: str, scenario, seeds) -> float:
    from training.evaluation.rollout import rollout

    t0 = time.perf_counter()
    rollout(policy, scenario, seeds, record_estimates=False)
    return time.perf_counter() - t0


def warm_up(names: list[str]) -> float:
    """Compile (or load from cache) the serial and parallel builds the runs will use."""
    import mas_envs
    from mas_envs.core import jit

    short = mas_envs.make_scenario("paper-fault-attack", duration=0.02)
    t0 = time.perf_counter()
    for name in ["zero", *names]:
        _rollout_seconds(name, short, [0])
        _rollout_seconds(name, short, max(jit.PARALLEL_MIN_ENVS, 16))
    return time.perf_counter() - t0


def bench(names: list[str], n_seeds: int, quick: bool, repeat: dict[str, int]) -> list[dict]:
    """Best of ``repeat[case]`` runs of every case (the machine may be shared)."""
    import mas_envs

    paper = mas_envs.make_scenario(
        "paper-fault-attack",
        control_dt=0.001,
        sim_dt=0.001,
        integrator="rk4",
        **({"duration": 5.0} if quick else {}),
    )
    batch = mas_envs.make_scenario("paper-fault-attack", **({"duration": 5.0} if quick else {}))
    rows = []
    for case, sc, seeds, target in (
        ("paper", paper, [0], TARGET_PAPER_S),
        ("batch", batch, n_seeds, TARGET_BATCH_S),
    ):
        best = lambda name: min(_rollout_seconds(name, sc, seeds) for _ in range(repeat[case]))  # noqa: B023
        env_s = best("zero")
        n_env = len(seeds) if isinstance(seeds, list) else seeds
        for name in names:
            total = best(name)
            rows.append({
                "case": case, "controller": name, "n_envs": n_env, "steps": sc.max_steps,
                "control_dt": sc.control_dt, "total_s": total, "env_only_s": env_s,
                "controller_s": total - env_s,
                "target_s": None if quick or (case == "batch" and n_env != 1024) else target,
            })  # fmt: skip
    return rows


def _compile_child() -> None:
    """Runs in a child with an empty NUMBA_CACHE_DIR: times the first calls."""
    out = {}
    t0 = time.perf_counter()
    import mas_envs  # noqa: F401  (imports the env kernel module)

    out["import_s"] = time.perf_counter() - t0
    from mas_envs.core import jit, kernel

    t0 = time.perf_counter()
    kernel.warm_up()
    out["env_kernel_serial_s"] = time.perf_counter() - t0
    import controllers

    core = mas_envs.BatchedCore(mas_envs.make_scenario("paper-fault-attack"), 2)
    obs = core.reset(seeds=[0, 1])
    from controllers import _kernels

    builds = (  # (controller, build, PARALLEL_MIN_ENVS, LANE_MIN_ENVS): force each build at E=2
        ("adaptive_fuzzy", "per_env", 10**9, 10**9), ("adaptive_fuzzy", "lanes_serial", 10**9, 1),
        ("adaptive_fuzzy", "lanes_parallel", 1, 1), ("smc_paper", "serial", 10**9, 1),
        ("smc_paper", "parallel", 1, 1),
    )  # fmt: skip
    for key, build, parallel_min, lane_min in builds:
        jit.PARALLEL_MIN_ENVS, _kernels.LANE_MIN_ENVS = parallel_min, lane_min
        ctl = controllers.make(key.replace("_", "-"), core)
        t0 = time.perf_counter()
        ctl.act_batch(obs)
        out[f"{key}_{build}_s"] = time.perf_counter() - t0
    print(json.dumps(out))


def measure_compile() -> dict:
    with tempfile.TemporaryDirectory(prefix="numba-cold-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        res = subprocess.run(
            [sys.executable, os.path.abspath(__file__), "--_compile-child"],
            env=env, capture_output=True, text=True, check=True,
        )  # fmt: skip
    return json.loads(res.stdout.strip().splitlines()[-1])


def _fmt(v, width, spec=".2f"):
    return f"{'-' if v is None else format(v, spec):>{width}}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="5 s episodes, 64 seeds (smoke run)")
    ap.add_argument("--seeds", type=int, default=None, help="batch size of case 2 (1024)")
    ap.add_argument("--controllers", default="adaptive-fuzzy", help="comma-separated names")
    ap.add_argument(
        "--repeat", type=int, default=None, help="best of N runs (default 3 paper, 1 batch)"
    )
    ap.add_argument("--cold", action="store_true", help="also time compiles from an empty cache")
    ap.add_argument("--omp-passive", action="store_true", help="OMP_WAIT_POLICY=passive")
    ap.add_argument("--json", metavar="PATH", help="write the results as JSON")
    ap.add_argument("--_compile-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._compile_child:
        _compile_child()
        return 0
    if args.omp_passive:
        os.environ["OMP_WAIT_POLICY"] = "passive"  # read when numba loads its OpenMP pool
    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    n_seeds = args.seeds or (64 if args.quick else 1024)

    compile_times = measure_compile() if args.cold else None
    warm = warm_up(names)
    repeat = {"paper": args.repeat or 3, "batch": args.repeat or 1}
    rows = bench(names, n_seeds, args.quick, repeat)

    import numba

    info = {
        "python": platform.python_version(), "machine": platform.machine(),
        "cpus": os.cpu_count(), "numba": numba.__version__,
        "threading_layer": numba.config.THREADING_LAYER,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "warm_up_s": warm, "repeat": repeat,
    }  # fmt: skip
    print(f"controller throughput ({info['cpus']} cpus, load {info['load_average']}, "
          f"OMP_WAIT_POLICY={info['omp_wait_policy']})")  # fmt: skip
    head = f"{'case':6} {'controller':24} {'envs':>5} {'steps':>6} {'total s':>8} {'env s':>8} {'ctrl s':>8} {'target':>7}  ok"
    print(head)
    print("-" * len(head))
    for r in rows:
        ok = "" if r["target_s"] is None else ("yes" if r["total_s"] < r["target_s"] else "NO")
        print(
            f"{r['case']:6} {r['controller']:24} {r['n_envs']:>5} {r['steps']:>6} "
            f"{_fmt(r['total_s'], 8)} {_fmt(r['env_only_s'], 8)} {_fmt(r['controller_s'], 8)} "
            f"{_fmt(r['target_s'], 7, '.0f')}  {ok}"
        )
    print("env s: the same run with the zero controller (env core + rollout loop)")
    if compile_times:
        print("cold compile (empty numba cache), seconds:")
        for k, v in compile_times.items():
            print(f"  {k:28} {v:7.2f}")
    if args.json:
        from mas_envs.files import write_json

        write_json(args.json, {"info": info, "rows": rows, "compile": compile_times}, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
