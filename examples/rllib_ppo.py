"""Multi-agent PPO with RLlib on the mas-envs ParallelEnv: one shared policy for every follower,
through RLlib's own ``ParallelPettingZooEnv`` — locally, or on a Ray cluster (the route for
training that outgrows one machine).

    pip install -e ".[clients]"
    python examples/rllib_ppo.py --iterations 5 --out runs/rllib-ppo
    python examples/rllib_ppo.py --address auto --env-runners 8     # on a running Ray cluster
    MAS_ENVS_RLLIB_CHECKPOINT=runs/rllib-ppo mas-envs compare --random-init \\
        --policy examples.rllib_ppo:policy

:func:`load_checkpoint` turns the saved checkpoint into a policy for ``mas-envs compare``
(``controllers.callable.CallablePolicy``: deterministic action = the Gaussian's mean, clipped to
[-1, 1]), measured on exactly the same metrics, scenarios and seeds as the analytic controllers.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

MODULE = "shared"


def _env_creator(cfg: dict):
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    import mas_envs

    return ParallelPettingZooEnv(
        mas_envs.parallel_env(cfg.get("scenario", "randomized"),
                              decision_interval=int(cfg.get("decision_interval", 10)))
    )  # fmt: skip


def build_config(args):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    register_env("mas_envs_leader_follower", _env_creator)
    return (
        PPOConfig()
        .environment("mas_envs_leader_follower",
                     env_config={"scenario": args.scenario,
                                 "decision_interval": args.decision_interval})
        .multi_agent(policies={MODULE}, policy_mapping_fn=lambda agent_id, *a, **k: MODULE)
        .env_runners(num_env_runners=args.env_runners, rollout_fragment_length="auto")
        .training(train_batch_size_per_learner=args.batch, minibatch_size=args.minibatch,
                  num_epochs=args.epochs, lr=3e-4, gamma=0.99)
        .debugging(seed=args.seed)
    )  # fmt: skip


def train(args) -> dict:
    import ray

    ray.init(address=args.address, include_dashboard=False, ignore_reinit_error=True,
             log_to_driver=False)  # fmt: skip
    algo = build_config(args).build_algo()
    log = []
    t0 = time.perf_counter()
    for it in range(args.iterations):
        t = time.perf_counter()
        res = algo.train()
        runners = res.get("env_runners", {})
        log.append({
            "iteration": it, "iteration_s": time.perf_counter() - t,
            "env_steps": runners.get("num_env_steps_sampled_lifetime"),
            "episode_return_mean": runners.get("episode_return_mean"),
        })  # fmt: skip
        print(json.dumps(log[-1]), flush=True)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    algo.save_to_path(str(out))
    (out / "mas_envs.json").write_text(json.dumps({"decision_interval": args.decision_interval,
                                                   "scenario": args.scenario, "log": log,
                                                   "wall_s": time.perf_counter() - t0}))  # fmt: skip
    algo.stop()
    ray.shutdown()
    return {"log": log}


def load_checkpoint(path: str | Path):
    """An RLlib checkpoint written by :func:`train` as a ``mas-envs compare`` policy."""
    import torch
    from ray.rllib.core.rl_module.rl_module import RLModule

    from controllers.callable import CallablePolicy

    path = Path(path).resolve()
    meta = json.loads((path / "mas_envs.json").read_text())
    module = RLModule.from_checkpoint(path / "learner_group" / "learner" / "rl_module" / MODULE)

    def act(obs: np.ndarray) -> np.ndarray:
        E, N, D = obs.shape
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(obs.reshape(E * N, D))})
        mean = out["action_dist_inputs"][:, :1].numpy()  # [mean, log_std] of a 1-D Gaussian
        return np.clip(mean.reshape(E, N), -1.0, 1.0).astype(float)

    act.decision_interval = meta["decision_interval"]
    return CallablePolicy(act, name=f"rllib-ppo:{path.name}")


def policy(obs: np.ndarray) -> np.ndarray:
    """``--policy examples.rllib_ppo:policy``: the checkpoint at $MAS_ENVS_RLLIB_CHECKPOINT."""
    if not hasattr(policy, "_pol"):
        policy._pol = load_checkpoint(os.environ.get("MAS_ENVS_RLLIB_CHECKPOINT", "runs/rllib-ppo"))
        policy.decision_interval = policy._pol.decision_interval
    return policy._pol.fn(obs)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="randomized")
    p.add_argument("--decision-interval", type=int, default=10)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--batch", type=int, default=4000, help="env steps per iteration")
    p.add_argument("--minibatch", type=int, default=500)
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--env-runners", type=int, default=0, help="remote env runners (0: local)")
    p.add_argument("--address", default=None, help="Ray cluster address (default: local Ray)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/rllib-ppo")
    train(p.parse_args(argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
