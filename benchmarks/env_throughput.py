"""Environment throughput in agent-steps per second.

An agent-step is one follower's one control step (for MPE2: one agent's one cycle).

Measured:

* ``parallel_env``: the PettingZoo ParallelEnv on ``paper-fault-attack`` stepped with
  pre-generated action dicts (reset when the episode ends, reset time included), alternated
  with the ``mpe2`` run ``--rounds`` times (default 9), the best of each;
* ``batched``: :class:`mas_envs.BatchedCore` at E in {1, 64, 1024, 4096} envs at the default
  settings (one step of the sixth-order ``rk6`` per 10 ms control step: 7 right-hand-side
  evaluations, docs/accuracy.md), pre-generated ``u`` arrays, done envs reset with a masked
  reset (included in the time); E = 4096 also with RK4 at h = 2.5 ms (16
  evaluations), side by side;
* ``mpe2``: ``mpe2.simple_spread_v4.parallel_env(N=3, continuous_actions=True)`` with
  pre-generated sampled actions, the same loop as ``parallel_env`` (skipped when mpe2 does
  not import).

* ``vmas``: VMAS ``simple_spread`` (N = 3, continuous) at E = 4096 on the CPU with 1 and 2
  torch threads, random actions (``pip install -e ".[bench]"``; skipped with a message when
  vmas does not import), alternated ``--vmas-rounds`` times (default 3) with the batched core
  at E = 4096, the best of each.

Targets: ParallelEnv >= 10x mpe2, batched at E = 4096 >= 2x VMAS simple_spread (2 torch
threads, same run) and >= 1e6 agent-steps/s at E = 64.

Usage: ``python benchmarks/env_throughput.py [--quick] [--rounds R] [--vmas-rounds R] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

BATCH_SIZES = (1, 64, 1024, 4096)
TARGET_PARALLEL_VS_MPE2 = 10.0
TARGET_BATCHED_VS_VMAS = 2.0
TARGET_BATCHED_64 = 1e6


def bench_parallel_env(steps: int, scenario: str = "paper-fault-attack") -> float:
    import mas_envs

    env = mas_envs.parallel_env(scenario)
    env.reset(seed=0)
    agents = list(env.possible_agents)
    rng = np.random.default_rng(0)
    raw = rng.uniform(-1.0, 1.0, size=(steps + 1, len(agents), 1)).astype(np.float32)
    actions = [{a: raw[k, i] for i, a in enumerate(agents)} for k in range(steps + 1)]
    env.step(actions[0])  # warm-up
    done_steps = 0
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        env.step(actions[k])
        done_steps += 1
        if not env.agents:
            env.reset()
    dt = time.perf_counter() - t0
    return done_steps * len(agents) / dt


def bench_mpe2(steps: int) -> float | None:
    try:
        from mpe2 import simple_spread_v4
    except Exception:  # noqa: BLE001 - any import failure means "not available"
        return None
    env = simple_spread_v4.parallel_env(N=3, continuous_actions=True, max_cycles=10**9)
    env.reset(seed=0)
    agents = list(env.agents)
    for i, a in enumerate(agents):
        env.action_space(a).seed(i)
    actions = [{a: env.action_space(a).sample() for a in agents} for _ in range(steps + 1)]
    env.step(actions[0])  # warm-up
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        env.step(actions[k])
        if not env.agents:
            env.reset()
    dt = time.perf_counter() - t0
    env.close()
    return steps * len(agents) / dt


def bench_vmas(n_envs: int, threads: int, min_seconds: float) -> float | None:
    """VMAS simple_spread agent-steps/s, or None when vmas is not installed."""
    try:
        import torch
        import vmas
    except Exception:  # noqa: BLE001 - any import failure means "not available"
        return None
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        env = vmas.make_env("simple_spread", num_envs=n_envs, device="cpu", continuous_actions=True,
                            n_agents=3, seed=0)  # fmt: skip
        env.reset()
        acts = [torch.rand(n_envs, 2) * 2 - 1 for _ in env.agents]
        for _ in range(3):
            env.step(acts)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < min_seconds:
            env.step(acts)
            n += 1
        return n * n_envs * len(env.agents) / (time.perf_counter() - t0)
    finally:
        torch.set_num_threads(old)


def bench_batched(n_envs: int, min_seconds: float, scenario: str = "paper-fault-attack",
                  **overrides):  # fmt: skip
    """Returns (agent-steps/s, steps, resets)."""
    import mas_envs

    sc = mas_envs.make_scenario(scenario, **overrides)
    core = mas_envs.BatchedCore(sc, n_envs)
    core.reset(seeds=0)
    rng = np.random.default_rng(n_envs)
    n_pre = 16
    us = rng.uniform(-sc.u_max, sc.u_max, size=(n_pre, n_envs, sc.n_agents))
    for k in range(3):  # warm-up (compilation, threads)
        core.step(us[k])
    t0 = time.perf_counter()
    core.step(us[3])
    one = max(time.perf_counter() - t0, 1e-6)
    n_steps = max(20, int(min_seconds / one))
    resets = 0
    t0 = time.perf_counter()
    for k in range(n_steps):
        res = core.step(us[k % n_pre])
        done = res.terminated | res.truncated
        if done.any():
            resets += int(done.sum())
            core.reset(mask=done)
    dt = time.perf_counter() - t0
    return n_steps * n_envs * sc.n_agents / dt, n_steps, resets


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer steps (smoke run)")
    p.add_argument("--json", metavar="PATH", help="write the results as JSON")
    p.add_argument("--steps", type=int, default=None, help="ParallelEnv / mpe2 steps")
    p.add_argument("--seconds", type=float, default=None, help="min time per batched size")
    p.add_argument("--rounds", type=int, default=9, help="ParallelEnv / mpe2 alternations")
    p.add_argument("--vmas-rounds", type=int, default=3, help="E = 4096 / VMAS alternations")
    args = p.parse_args(argv)
    steps = args.steps or (300 if args.quick else 2000)
    seconds = args.seconds or (0.3 if args.quick else 2.0)

    import numba

    import mas_envs  # noqa: F401 - compile / load the kernels before timing

    # alternated, the best of each: the ratio is not left to one busy moment of the machine
    # (with 3 rounds, three runs on one quiet afternoon gave 8.1x, 8.7x and 10.1x)
    pars, mpes = [], []
    for _ in range(args.rounds):
        pars.append(bench_parallel_env(steps))
        mpes.append(bench_mpe2(steps))
    par = max(pars)
    mpe = None if mpes[0] is None else max(mpes)
    batched, detail = {}, {}
    for e in BATCH_SIZES:
        rate, n, resets = bench_batched(e, seconds)
        batched[str(e)] = rate
        detail[e] = (n, resets)
    old_h = bench_batched(4096, seconds, integrator="rk4", sim_dt=0.0025)[0]
    n_threads = numba.get_num_threads()
    numba.set_num_threads(1)  # side by side with VMAS's 1 torch thread
    one_thread = bench_batched(4096, seconds)[0]
    numba.set_num_threads(n_threads)

    # E = 4096 and VMAS alternated, the best of each (measured once each, 1.31x to 1.98x in
    # three runs of one afternoon)
    at_4096, vmas_runs = [batched["4096"]], {1: [], 2: []}
    for r in range(args.vmas_rounds):
        if r:
            at_4096.append(bench_batched(4096, seconds)[0])
        for t in vmas_runs:
            vmas_runs[t].append(bench_vmas(4096, t, seconds))
    batched["4096"] = max(at_4096)
    vmas_rates = {t: None if None in runs else max(runs) for t, runs in vmas_runs.items()}
    if vmas_rates[1] is None:
        print("vmas not installed (pip install -e '.[bench]'): skipping the VMAS rows")
    rows = [("mas_envs ParallelEnv (paper-fault-attack)", par, "")]
    if mpe is not None:
        rows.append(("mpe2 simple_spread_v4 (N=3, continuous)", mpe, ""))
    for e in BATCH_SIZES:
        n, resets = detail[e]
        rows.append((f"BatchedCore E={e} ({n} steps, {resets} env resets)", batched[str(e)], ""))
    rows.append(("BatchedCore E=4096, RK4 at h = 2.5 ms (16 RHS evaluations per step)", old_h, ""))
    rows.append(("BatchedCore E=4096, 1 numba thread", one_thread, ""))
    for t, rate in vmas_rates.items():
        if rate is not None:
            rows.append((f"VMAS simple_spread E=4096, {t} torch thread(s)", rate, ""))

    print(
        f"# env throughput, agent-steps/s  (cpus={os.cpu_count()}, "
        f"numba threads={numba.get_num_threads()}, python {platform.python_version()}, "
        f"{'quick' if args.quick else 'full'} run)"
    )
    width = max(len(r[0]) for r in rows)
    print(f"{'what':<{width}}  {'agent-steps/s':>14}")
    print("-" * (width + 16))
    for name, rate, _ in rows:
        print(f"{name:<{width}}  {rate:>14,.0f}")
    print()
    print("targets:")
    if mpe is not None:
        ratio = par / mpe
        ok = ratio >= TARGET_PARALLEL_VS_MPE2
        print(
            f"  ParallelEnv >= {TARGET_PARALLEL_VS_MPE2:.0f}x mpe2: {ratio:.2f}x  "
            f"-> {'MET' if ok else 'NOT MET'}"
        )
    else:
        print("  ParallelEnv >= 10x mpe2: mpe2 not importable -> not measured")
    b = max(batched["4096"], one_thread)
    if vmas_rates[1] is not None:
        ratio = b / max(vmas_rates.values())  # the best of each, on this machine in this run
        ok = ratio >= TARGET_BATCHED_VS_VMAS
        print(f"  batched at E=4096 >= {TARGET_BATCHED_VS_VMAS:g}x VMAS simple_spread (best of "
              f"1/2 threads each): {ratio:.2f}x  -> {'MET' if ok else 'NOT MET'}")  # fmt: skip
    else:
        print("  batched at E=4096 >= 2x VMAS: vmas not importable -> not measured")

    b64 = batched["64"]
    print(f"  batched >= {TARGET_BATCHED_64:.0e} at E=64: {b64:.3e}  "
          f"-> {'MET' if b64 >= TARGET_BATCHED_64 else 'NOT MET'}")  # fmt: skip
    result = {"parallel_env": par, "batched": batched, "mpe2": mpe,
              "batched_4096_rk4_h2.5ms": old_h,
              "batched_4096_1_thread": one_thread,
              "sim_dt": mas_envs.make_scenario("paper-fault-attack").sim_dt,
              "integrator": mas_envs.make_scenario("paper-fault-attack").integrator,
              "vmas_simple_spread_4096": {str(t): r for t, r in vmas_rates.items()}}  # fmt: skip
    if args.json:
        from mas_envs.files import write_json

        write_json(args.json, result, indent=2)
        print(f"wrote {args.json}")
    return result


if __name__ == "__main__":
    main()
