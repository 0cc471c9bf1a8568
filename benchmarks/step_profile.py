"""Where one :meth:`BatchedCore.step` spends its time, at E = 1, 64 and 4096.

The core is reset on ``paper-fault-attack`` (default settings) and stepped under fixed random
commands (uniform in ±0.3·u_max, the accuracy study's open loop; the states stay in the
kernel's fast range); each part of a step is timed on its own, with the inputs a step gives it:

* ``kernel``: the integration kernel (:func:`mas_envs.core.kernel.control_step`, with the
  per-substep fault and channel signals ρ, ζ, d, Ω it evaluates inside);
* ``tail``: everything after the integration in one compiled pass
  (:func:`mas_envs.core.step_tail.step_tail`, threaded from E = 512 on): the clock, the
  leader's signal (a table on the control grid), the reward and divergence check (§10), the
  network's delivery (§4), the sensor deception Γ, a (eq. 2.2) and the observation assembly;
* ``python``: the rest of ``step()`` (argument handling, bookkeeping, the result), measured
  as the whole step minus the parts.

Then one decision held for 10 control steps (``step_held``, every learner's step at the
default decision interval) at E = 1, 8 and 32, in one compiled pass
(:mod:`mas_envs.core.held`) against the same hold taken step by step.

Usage: ``python benchmarks/step_profile.py [--json PATH] [--reps N] [--sim-dt H]`` (on a shared
machine with ``NUMBA_NUM_THREADS=1``: a busy second core makes the threaded kernel's time swing).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import mas_envs
from mas_envs.core import jit, kernel
from mas_envs.core.step_tail import step_tail, step_tail_parallel, tail_buffers
from mas_envs.files import write_json

BATCH_SIZES = (1, 64, 4096)
#: batch sizes of the held-decision rows: one env, and SAC's and PPO's default batches
HELD_BATCH_SIZES = (1, 8, 32)


def _per_call(fn, reps: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps


def profile(n_envs: int, reps: int, scenario: str = "paper-fault-attack", **overrides) -> dict:
    sc = mas_envs.make_scenario(scenario, **overrides)
    core = mas_envs.BatchedCore(sc, n_envs)
    core.reset(seeds=0)
    u = np.random.default_rng(0).uniform(-0.3, 0.3, (n_envs, sc.n_agents)) * sc.u_max
    core.step(u)
    t0 = core.time
    live = core._active.copy()
    # the tail on scratch copies of what it changes (the clock, divergence flags, leader
    # buffer): 5·reps calls stay inside the episode's control grid
    steps, div, leader = core.steps.copy(), core.diverged.copy(), core.network.leader.copy()
    glob = sc.graph.mode == "global"

    def tail():
        out = tail_buffers(*core.x.shape, core.obs_dim, glob)
        tail_fn = jit.dispatch(step_tail, step_tail_parallel, n_envs)  # what step() calls
        tail_fn(core.x, u, live, core._all_envs, steps, core._ref_grid, core._reward_t,
                  core.u_prev, div, leader, core._all_links, False, core.sensor,
                  core._has_sensor, core._offsets, core.obs_dim, glob, out)  # fmt: skip

    parts = {"kernel": lambda: core._integrate(u, t0, live), "tail": tail}
    # rounds over every part in turn, the best of each: a busy moment of the machine then
    # slows one round of every part, not all rounds of one part
    parts["step"] = lambda: core.step(u)  # 5·reps steps in all: still inside the episode
    best = dict.fromkeys(parts, np.inf)
    for _ in range(5):
        for name, fn in parts.items():
            best[name] = min(best[name], _per_call(fn, reps))
    total = best.pop("step")
    out = best
    out["python"] = max(total - sum(out.values()), 0.0)
    return {"n_envs": n_envs, "step_s": total, "parts_s": out,
            "agent_steps_per_s": n_envs * sc.n_agents / total,
            "substeps": sc.substeps, "sim_dt": sc.sim_dt}  # fmt: skip


class StepByStepCore(mas_envs.BatchedCore):
    """A core whose held decisions go step by step (its ``step`` is its own, so
    ``step_held`` does not take the one-pass hold of :mod:`mas_envs.core.held`)."""

    def step(self, u, advance=None):
        return super().step(u, advance)


def held(n_envs: int, reps: int, k: int = 10, scenario: str = "randomized") -> dict:
    """One held decision (``step_held(u, k)``, what every learner's step is at the default
    decision interval) in one compiled pass against the same hold step by step, on the
    training scenario; best of 5 alternating rounds."""
    sc = mas_envs.make_scenario(scenario)
    u = np.random.default_rng(0).uniform(-0.3, 0.3, (n_envs, sc.n_agents)) * sc.u_max
    cores = {
        "one_pass": mas_envs.BatchedCore(sc, n_envs),
        "step_by_step": StepByStepCore(sc, n_envs),
    }
    best = dict.fromkeys(cores, np.inf)
    for _ in range(5):
        for name, core in cores.items():
            core.reset(seeds=0)  # reps holds stay inside the episode
            best[name] = min(best[name], _per_call(lambda c=core: c.step_held(u, k), reps))
    return {"n_envs": n_envs, "k": k, "scenario": scenario, **{f"{n}_s": v for n, v in best.items()},
            "speedup": best["step_by_step"] / best["one_pass"],
            "agent_steps_per_s": n_envs * sc.n_agents * k / best["one_pass"]}  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json")
    p.add_argument("--reps", type=int, default=0, help="calls per timing (default: by E)")
    p.add_argument("--sim-dt", type=float, help="integration step (default: the scenario's)")
    args = p.parse_args(argv)
    kernel.warm_up()
    rows = []
    for n in BATCH_SIZES:
        over = {} if args.sim_dt is None else {"sim_dt": args.sim_dt}
        r = profile(n, args.reps or (200 if n <= 64 else 40), **over)
        rows.append(r)
        tot = r["step_s"]
        split = "  ".join(
            f"{k} {v * 1e6:7.1f} us ({v / tot:4.0%})" for k, v in r["parts_s"].items()
        )
        print(f"E = {n:5d}: step {tot * 1e6:8.1f} us ({r['agent_steps_per_s'] / 1e6:.2f} M "
              f"agent-steps/s)  {split}", flush=True)  # fmt: skip
    holds = []
    for n in HELD_BATCH_SIZES:
        r = held(n, args.reps or 15)
        holds.append(r)
        print(f"E = {n:5d}: a decision held for {r['k']} steps: one pass {r['one_pass_s'] * 1e6:7.0f} "
              f"us, step by step {r['step_by_step_s'] * 1e6:7.0f} us ({r['speedup']:.2f}x; "
              f"{r['agent_steps_per_s'] / 1e6:.2f} M agent-steps/s)", flush=True)  # fmt: skip
    if args.json:
        write_json(args.json, {"benchmark": "step_profile", "scenario": "paper-fault-attack",
                       "rows": rows, "held": holds}, indent=2)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
