"""The batched clients against the bare core, side by side in one run (ratios, since absolute
speeds on a shared machine vary by tens of per cent):

* Gymnasium ``make_vec(..., "vector_entry_point")`` vs ``make_vec(..., "sync")`` at E = 64
  (env steps/s; target: >= 20x), the bare core at E = 64 for reference;
* the native TorchRL env (``mas_envs.torchrl_env``) ``rollout`` at E = 1024 vs the bare core's
  ``step`` at E = 1024, both under a zero command and torch's default threads, and the same at
  a decision interval of 10 against ``step_held`` (agent steps/s; target: >= 50 %);
* TorchRL's ``PettingZooWrapper`` over the ParallelEnv with full and with lean infos
  (``lean_info=True``) vs the bare ParallelEnv (steps/s).

Each pair is timed alternately ``--reps`` times; the figure is the median of the per-rep
ratios. Needs the ``clients`` extra (TorchRL) for the last two; prints a table and writes JSON.

    OMP_NUM_THREADS=1 python benchmarks/clients_throughput.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import mas_envs
from mas_envs.files import write_json

SCENARIO = "paper-fault-attack"
OUT = Path(__file__).parent / "results" / "clients_throughput.json"


def _rate(fn, units: float, min_s: float) -> float:
    """``units`` per second of ``fn`` (repeated until ``min_s`` has passed)."""
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        dt = time.perf_counter() - t0
        if dt >= min_s:
            return n * units / dt


def _pair(name, a, b, units_a, units_b, reps, min_s) -> dict:
    ra, rb = [], []
    for _ in range(reps):
        ra.append(_rate(a, units_a, min_s))
        rb.append(_rate(b, units_b, min_s))
    ratios = [x / y for x, y in zip(ra, rb)]
    return {"name": name, "a_per_s": statistics.median(ra), "b_per_s": statistics.median(rb),
            "ratio_median": statistics.median(ratios), "ratios": ratios}  # fmt: skip


def gym_vector(E: int, steps: int, reps: int, min_s: float) -> dict:
    import gymnasium as gym

    vec = gym.make_vec(mas_envs.GYM_ID, num_envs=E, vectorization_mode="vector_entry_point",
                       scenario=SCENARIO)  # fmt: skip
    sync = gym.make_vec(mas_envs.GYM_ID, num_envs=E, vectorization_mode="sync", scenario=SCENARIO)
    core = mas_envs.BatchedCore(mas_envs.make_scenario(SCENARIO), E)
    a = np.zeros((E, core.n_agents), np.float32)
    u = np.zeros((E, core.n_agents))
    for env in (vec, sync):
        env.reset(seed=0)
        env.step(a)
    core.reset(seeds=0)
    core.step(u)

    def run(env):
        return lambda: [env.step(a) for _ in range(steps)]

    res = _pair("gymnasium vector_entry_point / sync", run(vec), run(sync), E * steps, E * steps,
                reps, min_s)  # fmt: skip
    res["core_env_steps_per_s"] = _rate(lambda: [core.step(u) for _ in range(steps)], E * steps,
                                        min_s)  # fmt: skip
    res.update(n_envs=E, unit="env steps/s", target_ratio=20.0)
    return res


def torchrl_native(E: int, steps: int, reps: int, min_s: float, k: int = 1) -> dict:
    """``torchrl_env`` rollout against the bare core, both under the same zero command (no env
    diverges) and torch's default threads, both resetting the envs whose episode ends (every
    ``max_steps / k`` decisions); ``k`` > 1: one decision per ``k`` control steps on both
    sides (the rollout against ``step_held``)."""
    import torch

    from mas_envs.integrations.torchrl_env import GROUP

    env = mas_envs.torchrl_env(SCENARIO, n_envs=E, decision_interval=k)
    env.set_seed(0)
    zero = torch.zeros((E, env.n_agents, 1))

    def policy(td):
        return td.set((GROUP, "action"), zero)

    env.rollout(3, policy)
    core = mas_envs.BatchedCore(mas_envs.make_scenario(SCENARIO), E)
    core.reset(seeds=0)
    u = np.zeros((E, core.n_agents))

    def bare():  # resets where an episode ends, as the rollout does
        for _ in range(steps):
            res = core.step_held(u, k) if k > 1 else core.step(u)
            done = res.terminated | res.truncated
            if done.any():
                core.reset(mask=done)

    def rollout():
        env.rollout(steps, policy, break_when_any_done=False)

    N = core.n_agents
    name = "torchrl_env rollout / bare core" + (f" (decision interval {k})" if k > 1 else "")
    res = _pair(name, rollout, bare, E * N * steps * k, E * N * steps * k, reps, min_s)
    res.update(n_envs=E, decision_interval=k, unit="agent steps/s", actions="zero, both sides",
               torch_threads=torch.get_num_threads(), target_ratio=0.5)  # fmt: skip
    return res


def pettingzoo_wrapper(steps: int, reps: int, min_s: float) -> dict:
    import torch
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    torch.set_num_threads(1)
    full = PettingZooWrapper(mas_envs.parallel_env(SCENARIO), use_mask=False)
    lean = PettingZooWrapper(mas_envs.parallel_env(SCENARIO, lean_info=True), use_mask=False)
    bare = mas_envs.parallel_env(SCENARIO)
    bare.reset(seed=0)
    zero = {a: np.zeros(1, np.float32) for a in bare.possible_agents}
    for w in (full, lean):
        w.rollout(3)

    def bare_run():
        for _ in range(steps):
            if not bare.agents:  # the time limit: a new episode, as the wrapper's rollout does
                bare.reset()
            bare.step(zero)

    out = {"steps": steps, "unit": "env steps/s"}
    rf, rl, rb = [], [], []
    for _ in range(reps):
        rf.append(_rate(lambda: full.rollout(steps, break_when_any_done=False), steps, min_s))
        rl.append(_rate(lambda: lean.rollout(steps, break_when_any_done=False), steps, min_s))
        rb.append(_rate(bare_run, steps, min_s))
    out.update(
        full_per_s=statistics.median(rf), lean_per_s=statistics.median(rl),
        bare_parallel_env_per_s=statistics.median(rb),
        lean_over_full=statistics.median([x / y for x, y in zip(rl, rf)]),
        bare_over_full=statistics.median([b / x for b, x in zip(rb, rf)]),
        bare_over_lean=statistics.median([b / x for b, x in zip(rb, rl)]),
    )  # fmt: skip
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer, shorter repetitions")
    p.add_argument("--reps", type=int, default=None)
    p.add_argument(
        "--json", type=Path, default=OUT, help=f"where to write (default {OUT.name} in results/)"
    )
    args = p.parse_args(argv)
    reps = args.reps or (2 if args.quick else 5)
    min_s = 0.5 if args.quick else 1.5
    results: dict = {
        "scenario": SCENARIO, "reps": reps, "min_s_per_timing": min_s,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS")},
    }  # fmt: skip
    results["gymnasium_vector"] = g = gym_vector(64, 50, reps, min_s)
    print(f"Gymnasium E=64: vector_entry_point {g['a_per_s']:,.0f} vs sync {g['b_per_s']:,.0f} "
          f"env steps/s -> {g['ratio_median']:.1f}x (target >= 20x); bare core "
          f"{g['core_env_steps_per_s']:,.0f}")  # fmt: skip
    try:
        import torchrl  # noqa: F401
    except ImportError:
        print(
            "torchrl is not installed: the TorchRL rows are skipped (pip install -e '.[clients]')"
        )
    else:
        results["torchrl_native"] = t = torchrl_native(1024, 20, reps, min_s)
        results["torchrl_native_k10"] = t10 = torchrl_native(1024, 5, reps, min_s, k=10)
        for key, r in (("step", t), ("step_held, k = 10", t10)):
            print(f"TorchRL native E=1024 ({key}, zero actions, {r['torch_threads']} torch "
                  f"threads): rollout {r['a_per_s']:,.0f} vs bare core {r['b_per_s']:,.0f} "
                  f"agent steps/s -> {r['ratio_median']:.0%} (target >= 50 %)")  # fmt: skip
        results["pettingzoo_wrapper"] = w = pettingzoo_wrapper(100, reps, min_s)
        print(f"TorchRL PettingZooWrapper: full infos {w['full_per_s']:,.0f}, lean "
              f"{w['lean_per_s']:,.0f} steps/s (lean/full {w['lean_over_full']:.1f}x); bare "
              f"ParallelEnv {w['bare_parallel_env_per_s']:,.0f} ({w['bare_over_full']:.0f}x full, "
              f"{w['bare_over_lean']:.0f}x lean)")  # fmt: skip
    args.json.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.json, results, indent=2)
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
