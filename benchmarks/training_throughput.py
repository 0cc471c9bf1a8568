"""PPO training throughput: the native VecEnv against the SuperSuit-wrapped ParallelEnv.

Both variants train Stable-Baselines3 PPO with its default hyper-parameters (``n_steps=2048``,
``batch_size=64``, ``n_epochs=10``, MlpPolicy 64-64; only ``seed`` and, with ``--quick``,
``n_steps`` are set) on the same scenario (``paper-fault-attack``), in the same process, with
the same number of slots (one slot = one follower acting under the shared policy):

* ``native``: :class:`mas_envs.integrations.vec_env.MultiAgentVecEnv` with ``E`` batched envs × N = 4
  followers (default E = 4: 16 slots);
* ``supersuit``: ``supersuit.pettingzoo_env_to_vec_env_v1(mas_envs.parallel_env(...))``
  concatenated ``E`` times with ``concat_vec_envs_v1(..., num_cpus=0,
  base_class="stable_baselines3")`` (4 ParallelEnv copies × 4 agents: 16 slots). SuperSuit's
  ``seed()`` is broken with SB3 2.x (``ConcatVecEnv`` has no ``seed``), so PPO gets
  ``seed=None`` after a manual ``set_random_seed`` and the envs are seeded by
  ``venv.venv.reset(seed=...)``.

* ``defaults``: the project's own training set-up, ``TrainConfig()`` as ``mas-envs train
  --algo ppo`` builds it (``training.train.make_vec_env`` → VecMonitor → VecNormalize,
  ``build_model``): 32 envs × 4 followers, one decision per 10 control steps, the project's
  PPO hyper-parameters. Its fps are *decisions* per second (target >= 5,000) and its env share
  counts the 10 control steps of every decision (target <= 15 %).

Measured per variant: the wall time of ``model.learn(timesteps)`` -> fps (env steps of one
slot per second, SB3's ``num_timesteps`` convention); the time spent inside the VecEnv
(``reset`` + ``step_async`` + ``step_wait``, by a timing ``VecEnvWrapper`` directly around the
env) and its share of the learn time (target <= 15 % on the native VecEnv); the split of the
learn time into rollout collection and gradient updates, and the collection-only fps
(timesteps / collection time: env + policy inference, without the gradient updates, which are
the same work in both variants). Ratios use each variant's fastest repeat; the env share is
the worst native repeat.

PyTorch runs with ``--torch-threads`` intra-op threads (default 1: on a small CPU box, and
especially when another job shares it, one thread is several times faster for 64-64 MLPs
than the default of one thread per core; ``0`` keeps PyTorch's default).

Usage: ``python benchmarks/training_throughput.py [--quick] [--repeats K] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from typing import Any

import numpy as np

TARGET_ENV_SHARE = 0.15  # the env's share of PPO's wall time that the project aims below


def _timing_wrapper(venv):
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class TimedVecEnv(VecEnvWrapper):
        """Accumulates the wall time spent in the wrapped VecEnv."""

        def __init__(self, venv):
            super().__init__(venv)
            self.env_time = 0.0
            self.env_calls = 0

        def reset(self):
            t0 = time.perf_counter()
            obs = self.venv.reset()
            self.env_time += time.perf_counter() - t0
            return obs

        def step_async(self, actions):
            t0 = time.perf_counter()
            self.venv.step_async(actions)
            self.env_time += time.perf_counter() - t0

        def step_wait(self):
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            self.env_time += time.perf_counter() - t0
            self.env_calls += 1
            return out

        def seed(self, seed=None):
            try:
                return self.venv.seed(seed)
            except AttributeError:  # SuperSuit's ConcatVecEnv has no seed()
                return [None] * self.num_envs

    return TimedVecEnv(venv)


def make_native(scenario: str, n_envs: int, seed: int):
    from mas_envs.integrations.vec_env import MultiAgentVecEnv

    venv = MultiAgentVecEnv(scenario, n_envs=n_envs)
    venv.seed(seed)
    return venv


def make_supersuit(scenario: str, n_envs: int, seed: int):
    import supersuit as ss

    import mas_envs

    markov = ss.pettingzoo_env_to_vec_env_v1(mas_envs.parallel_env(scenario))
    venv = ss.concat_vec_envs_v1(
        markov, num_vec_envs=n_envs, num_cpus=0, base_class="stable_baselines3"
    )
    venv.venv.reset(seed=seed)  # copy i seeded seed + i; later resets continue the generators
    return venv


def bench_defaults(timesteps: int, seed: int) -> dict[str, Any]:
    """PPO exactly as ``mas-envs train --algo ppo`` builds it (no evaluation callbacks)."""
    from training.config import TrainConfig
    from training.train import _wrap, build_model, make_vec_env

    cfg = TrainConfig(seed=seed)
    timed = _timing_wrapper(make_vec_env(cfg))
    model = build_model(cfg, _wrap(cfg, timed), None)
    return _timed_learn("defaults", model, timed, timesteps)


def _timed_learn(variant: str, model, venv, timesteps: int) -> dict[str, Any]:
    phases = {"collect": 0.0, "train": 0.0}

    def timed(name, fn):
        def run(*args, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kw)
            finally:
                phases[name] += time.perf_counter() - t0

        return run

    model.collect_rollouts = timed("collect", model.collect_rollouts)
    model.train = timed("train", model.train)
    venv.env_time = 0.0
    t0 = time.perf_counter()
    model.learn(timesteps)
    wall = time.perf_counter() - t0
    return {
        "variant": variant,
        "slots": venv.num_envs,
        "n_steps": model.n_steps,
        "rollout_size": model.n_steps * venv.num_envs,
        "timesteps": int(model.num_timesteps),
        "learn_s": wall,
        "fps": model.num_timesteps / wall,
        "env_s": venv.env_time,
        "env_share": venv.env_time / wall,
        "env_us_per_vec_step": 1e6 * venv.env_time / max(venv.env_calls, 1),
        "collect_s": phases["collect"],
        "collect_fps": model.num_timesteps / phases["collect"],
        "train_s": phases["train"],
    }


def bench(variant: str, scenario: str, n_envs: int, timesteps: int, n_steps: int | None,
          seed: int) -> dict[str, Any]:  # fmt: skip
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    make = make_native if variant == "native" else make_supersuit
    with warnings.catch_warnings():  # SuperSuit's wrapper cannot answer get_attr("render_mode")
        warnings.filterwarnings("ignore", message="The `render_mode` attribute")
        venv = _timing_wrapper(make(scenario, n_envs, seed))
    kwargs: dict[str, Any] = {"verbose": 0, "device": "cpu"}
    if n_steps is not None:
        kwargs["n_steps"] = n_steps
    if variant == "native":
        kwargs["seed"] = seed
    else:
        set_random_seed(seed)  # PPO(seed=...) would call the broken SuperSuit seed()
    model = PPO("MlpPolicy", venv, **kwargs)
    return _timed_learn(variant, model, venv, timesteps)


def load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-fault-attack")
    p.add_argument("--n-envs", type=int, default=4, help="native envs E = SuperSuit copies")
    p.add_argument("--rollouts", type=int, default=2, help="PPO rollouts (iterations) to time")
    p.add_argument("--n-steps", type=int, default=None, help="PPO n_steps (default SB3's 2048)")
    p.add_argument("--quick", action="store_true", help="n_steps 256, one rollout")
    p.add_argument("--repeats", type=int, default=1, help="alternate the variants K times")
    p.add_argument("--torch-threads", type=int, default=1, help="0 = PyTorch default")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--skip-supersuit", action="store_true")
    p.add_argument(
        "--defaults-timesteps",
        type=int,
        default=200_000,
        help="decisions of the `defaults` variant (0 skips it)",
    )
    p.add_argument("--json", help="write the results to this JSON file")
    args = p.parse_args(argv)
    import stable_baselines3
    import torch

    if args.torch_threads > 0:
        torch.set_num_threads(args.torch_threads)
    n_steps = 256 if args.quick and args.n_steps is None else args.n_steps
    rollouts = 1 if args.quick else args.rollouts
    import mas_envs

    n_agents = mas_envs.make_scenario(args.scenario).n_agents
    slots = args.n_envs * n_agents
    timesteps = rollouts * (n_steps or 2048) * slots
    variants = ["native"]
    if not args.skip_supersuit:
        try:
            import supersuit  # noqa: F401

            variants.append("supersuit")
        except ImportError:
            print("supersuit not installed: skipping the SuperSuit variant")
    load_before = load_average()
    # warm-up: numba kernels and torch, outside the timings
    bench("native", args.scenario, 1, 64, 64 // n_agents, args.seed)
    rows = []
    for rep in range(args.repeats):
        for v in variants:
            row = bench(v, args.scenario, args.n_envs, timesteps, n_steps, args.seed)
            row["repeat"] = rep
            rows.append(row)
        if args.defaults_timesteps > 0:
            row = bench_defaults(args.defaults_timesteps, args.seed)
            row["repeat"] = rep
            rows.append(row)
    if args.defaults_timesteps > 0:
        variants.append("defaults")
    best = {
        v: max((r for r in rows if r["variant"] == v), key=lambda r: r["fps"]) for v in variants
    }

    print(f"\nPPO (SB3 {stable_baselines3.__version__} defaults, n_steps={n_steps or 2048}) on "
          f"{args.scenario}: {slots} slots ({args.n_envs} envs x {n_agents} followers), "
          f"{timesteps} timesteps, torch threads {torch.get_num_threads()}, "
          f"load average {load_before}\n")  # fmt: skip
    head = (f"{'variant':<10} {'rep':>3} {'fps':>8} {'learn s':>8} {'env s':>7} {'env share':>9} "
            f"{'env us/step':>11} {'collect s':>9} {'collect fps':>11} {'train s':>8}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['variant']:<10} {r['repeat']:>3} {r['fps']:>8.0f} {r['learn_s']:>8.2f} "
              f"{r['env_s']:>7.2f} {100 * r['env_share']:>8.1f}% {r['env_us_per_vec_step']:>11.0f} "
              f"{r['collect_s']:>9.2f} {r['collect_fps']:>11.0f} {r['train_s']:>8.2f}")  # fmt: skip
    native = best["native"]
    share = max(r["env_share"] for r in rows if r["variant"] == "native")  # the worst repeat
    ok = share <= TARGET_ENV_SHARE
    print(f"\nnative env share of PPO wall time (worst repeat): {100 * share:.1f} % "
          f"(target <= {100 * TARGET_ENV_SHARE:.0f} %: {'met' if ok else 'NOT met'})")  # fmt: skip
    summary: dict[str, Any] = {"native_env_share": share, "env_share_target_met": ok}
    if "defaults" in best:
        d = best["defaults"]
        d_share = max(r["env_share"] for r in rows if r["variant"] == "defaults")
        summary |= {"defaults_decisions_per_s": d["fps"], "defaults_env_share": d_share,
                    "defaults_targets_met": d["fps"] >= 5000 and d_share <= TARGET_ENV_SHARE}  # fmt: skip
        print(f"project defaults (PPO, k = 10): {d['fps']:,.0f} decisions/s (target >= 5,000), env "
              f"share {100 * d_share:.1f} % (target <= {100 * TARGET_ENV_SHARE:.0f} %)")  # fmt: skip
    if "supersuit" in best:
        ss = best["supersuit"]
        summary["fps_native_over_supersuit"] = native["fps"] / ss["fps"]
        summary["env_time_supersuit_over_native"] = ss["env_s"] / native["env_s"]
        summary["collect_fps_native_over_supersuit"] = native["collect_fps"] / ss["collect_fps"]
        print(f"native / supersuit fps: {summary['fps_native_over_supersuit']:.2f}x (collection "
              f"only: {summary['collect_fps_native_over_supersuit']:.2f}x); "
              f"env time per vec step: {native['env_us_per_vec_step']:.0f} us vs "
              f"{ss['env_us_per_vec_step']:.0f} us "
              f"({summary['env_time_supersuit_over_native']:.1f}x)")  # fmt: skip
    load_after = load_average()
    if load_after and load_after[0] > (os.cpu_count() or 1) * 0.75:
        print(f"note: load average {load_after} on {os.cpu_count()} CPUs: another job shares the "
              "machine; absolute fps are low, ratios are the meaningful numbers")  # fmt: skip
    if args.json:
        out = {
            "benchmark": "training_throughput",
            "scenario": args.scenario,
            "slots": slots,
            "n_envs": args.n_envs,
            "timesteps": timesteps,
            "n_steps": n_steps or 2048,
            "torch_threads": torch.get_num_threads(),
            "repeats": args.repeats,
            "load_average": {"before": load_before, "after": load_after},
            "machine": {
                "platform": platform.platform(),
                "cpus": os.cpu_count(),
                "python": platform.python_version(),
            },  # fmt: skip
            "versions": {
                "stable_baselines3": stable_baselines3.__version__,
                "torch": torch.__version__,
                "numpy": np.__version__,
            },  # fmt: skip
            "rows": rows,
            "summary": summary,
        }
        from mas_envs.files import write_json

        write_json(args.json, out, indent=2)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
