"""BenchMARL's MAPPO (or IPPO, MASAC), unchanged, on a mas-envs task over the native TorchRL env.

    pip install --no-deps benchmarl            # after the clients extra (README, "Clients")
    python examples/benchmarl_mappo.py --iterations 20 --out runs/benchmarl-mappo
    mas-envs compare --random-init --policy runs/benchmarl-mappo

The task is :class:`mas_envs.integrations.benchmarl.MasEnvsTask` (a preset, default ``randomized``), the
algorithm, model and experiment configs are BenchMARL's own YAML defaults with only the budget
changed here: iterations, learning rate 3e-4 (BenchMARL: 5e-5), 4 passes of minibatches of
1000 over each batch of 6000 decisions (BenchMARL: 45 passes of 400, about a minute of
gradient steps per iteration on 2 CPU cores), no evaluation, loggers or checkpoints. The trained
policy is exported as ``DIR/policy.pt`` — its deterministic actor traced to TorchScript,
``(B, N, D)`` observations -> ``(B, N, 1)`` actions — and ``DIR/meta.json``; ``mas-envs
compare --policy DIR`` loads it (``training.torchrl_policy``) without BenchMARL and measures it
on the same scenarios, seeds and metrics as the analytic controllers.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from torch import nn

ALGORITHMS = ("mappo", "ippo", "masac")


def make_experiment(args):
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from mas_envs.integrations.benchmarl import MasEnvsTask

    algo = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}[args.algorithm]
    task = MasEnvsTask[args.scenario.upper().replace("-", "_")].get_task(
        config={"decision_interval": args.decision_interval}
    )
    cfg = ExperimentConfig.get_from_yaml()
    frames = args.frames_per_batch
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_iters, cfg.max_n_frames = args.iterations, None
    cfg.on_policy_collected_frames_per_batch = frames
    cfg.on_policy_n_envs_per_worker = args.n_envs
    cfg.on_policy_n_minibatch_iters = args.minibatch_iters
    cfg.on_policy_minibatch_size = args.minibatch
    cfg.off_policy_collected_frames_per_batch = frames
    cfg.off_policy_n_envs_per_worker = args.n_envs
    cfg.off_policy_n_optimizer_steps = args.minibatch_iters
    cfg.off_policy_train_batch_size = args.minibatch
    cfg.off_policy_memory_size = max(10 * frames, 10_000)
    cfg.lr = args.lr
    cfg.evaluation, cfg.render, cfg.loggers, cfg.create_json = False, False, [], False
    cfg.checkpoint_at_end, cfg.checkpoint_interval = False, 0
    out = Path(args.out)
    (out / "benchmarl").mkdir(parents=True, exist_ok=True)
    cfg.save_folder = str(out / "benchmarl")
    return Experiment(task=task, algorithm_config=algo.get_from_yaml(),
                      model_config=MlpConfig.get_from_yaml(), seed=args.seed, config=cfg)  # fmt: skip


class DeterministicActor(nn.Module):
    """``(B, N, D)`` observations -> the deterministic ``(B, N, 1)`` action of BenchMARL's
    Tanh-Normal actor: ``low + (high - low)·(tanh(loc) + 1)/2``, ``loc`` from the policy's own
    network module (the distribution module is left out: TorchScript cannot hold it);
    :func:`export_policy` checks it equals the policy in ``DETERMINISTIC`` mode."""

    def __init__(self, net: nn.Module, group: str, low: torch.Tensor, high: torch.Tensor):
        super().__init__()
        self.net, self.group = net, group
        self.register_buffer("low", low.detach().clone())
        self.register_buffer("high", high.detach().clone())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        from tensordict import TensorDict

        td = TensorDict({self.group: {"observation": obs}}, batch_size=obs.shape[:1])
        loc = self.net(td).get((self.group, "loc"))
        return self.low + (self.high - self.low) * (torch.tanh(loc) + 1.0) / 2.0


def _loc_module(policy: nn.Module, group: str) -> nn.Module:
    """The module of ``policy`` that writes ``(group, "loc")`` (its network)."""
    from tensordict.nn import ProbabilisticTensorDictModule, TensorDictModuleBase

    for mod in policy.modules():
        if (
            isinstance(mod, TensorDictModuleBase)
            and not isinstance(mod, ProbabilisticTensorDictModule)
            and (group, "loc") in getattr(mod, "out_keys", [])
            and (group, "action") not in getattr(mod, "out_keys", [])
        ):
            return mod
    raise ValueError("the policy has no module writing (group, 'loc'): not a Tanh-Normal actor")


def export_policy(experiment, args, log: list) -> Path:
    """``DIR/policy.pt`` (TorchScript) and ``DIR/meta.json`` for ``mas-envs compare --policy``."""
    import copy

    from torchrl.envs.utils import ExplorationType, set_exploration_type

    import mas_envs
    from mas_envs.integrations.benchmarl import GROUP

    env = experiment.test_env
    n, d = env.n_agents, env.core.obs_dim
    policy = copy.deepcopy(experiment.policy).requires_grad_(False).eval()
    spec = env.full_action_spec_unbatched[GROUP, "action"]
    actor = DeterministicActor(_loc_module(policy, GROUP), GROUP, spec.space.low, spec.space.high)
    with torch.no_grad():
        # a function, not the module (its vmapped parameters are no TorchScript attributes):
        # the weights become constants of the traced graph
        traced = torch.jit.trace(lambda obs: actor(obs), torch.zeros(2, n, d), check_trace=False,
                                 strict=False)  # fmt: skip
        from tensordict import TensorDict

        probe = torch.randn(7, n, d) * 3
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            ref = policy(TensorDict({GROUP: {"observation": probe}}, batch_size=[7]))
        want = ref.get((GROUP, "action"))
        got = traced(probe)
        if not torch.allclose(got, want, atol=1e-5):
            raise RuntimeError(
                f"exported actor differs from the policy by {(got - want).abs().max()}"
            )
    out = Path(args.out)
    traced.save(str(out / "policy.pt"))
    sc = mas_envs.make_scenario(args.scenario)
    meta = {
        "format": "mas-envs/torchscript-actor-v1",
        "name": f"benchmarl-{args.algorithm}:{out.name}",
        "algorithm": args.algorithm, "scenario": args.scenario, "seed": args.seed,
        "decision_interval": args.decision_interval, "control_dt": sc.control_dt,
        "n_agents": n, "obs_dim": d,
        "observation_layout": {k: [v.start, v.stop] for k, v in sc.observation_layout.items()},
        "iterations": args.iterations, "frames": log[-1]["frames"], "log": log,
    }  # fmt: skip
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    return out


def train(args) -> dict:
    torch.manual_seed(args.seed)
    experiment = make_experiment(args)
    log: list[dict] = []
    t0 = time.perf_counter()
    experiment.run()
    wall = time.perf_counter() - t0
    frames = experiment.total_frames
    log.append({"frames": int(frames), "iterations": int(experiment.n_iters_performed),
                "wall_s": wall, "mean_return": _mean_return(experiment)})  # fmt: skip
    out = export_policy(experiment, args, log)
    print(json.dumps(log[-1]), flush=True)
    print(f"policy: {out / 'policy.pt'}  (mas-envs compare --policy {out})")
    return {"log": log, "out": str(out)}


def _mean_return(experiment) -> float | None:
    """The mean undiscounted return of 4 deterministic episodes of the trained policy (per
    follower and decision, summed over the episode)."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from mas_envs.integrations.benchmarl import GROUP

    env = experiment.test_env
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(experiment.max_steps, experiment.policy, break_when_any_done=True)
    return float(td.get(("next", GROUP, "reward")).sum(-3).mean())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algorithm", choices=ALGORITHMS, default="mappo")
    p.add_argument("--scenario", default="randomized")
    p.add_argument("--decision-interval", type=int, default=10)
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--n-envs", type=int, default=30, help="batched envs of the collector")
    p.add_argument("--frames-per-batch", type=int, default=6000, help="decisions per iteration")
    p.add_argument("--minibatch", type=int, default=1000)
    p.add_argument(
        "--minibatch-iters",
        type=int,
        default=4,
        help="passes over the batch per iteration (on-policy; off-policy: gradient steps)",
    )
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/benchmarl-mappo")
    train(p.parse_args(argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
