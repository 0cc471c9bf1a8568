"""``mas-envs train``: its arguments (built without importing torch, so ``mas-envs list`` and
``--help`` stay light) and the command, which runs :func:`training.train.train`."""

from __future__ import annotations

import argparse
import signal
import time
from pathlib import Path

from training.config import ALGO_NAMES, TrainConfig


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--algo", choices=list(ALGO_NAMES),
        help="the learner (default ppo); sac / td3 are SB3's, sac-sliding / td3-sliding add "
        "the sliding term to the actor's loss",
    )  # fmt: skip
    p.add_argument("--scenario", help="training scenario: a preset or a YAML file (default "
                   "randomized)")  # fmt: skip
    p.add_argument("--timesteps", type=int,
                   help="agent-steps to train for (default per algo: ppo 2,000,000, others 100,000)")  # fmt: skip
    p.add_argument("--n-envs", type=int, dest="n_envs",
                   help="batched envs (default per algo: ppo 32, others 8)")  # fmt: skip
    p.add_argument("--seed", type=int, help="seeds the policy, the envs and evaluation (default 0)")
    p.add_argument("--mode", choices=["shared", "central"],
                   help="shared: one policy for every follower (default); central: one policy "
                   "acting for all followers on the Gymnasium view")  # fmt: skip
    p.add_argument("--residual", help="analytic controller to correct, e.g. adaptive-fuzzy")
    p.add_argument("--residual-scale", type=float, dest="residual_scale",
                   help="scale of the learned correction in normalised action units (default 0.2)")  # fmt: skip
    p.add_argument(
        "--decision-interval",
        type=int,
        dest="decision_interval",
        help="control steps per decision (default per algorithm: 10, one decision per 0.1 s; "
        "2 for sac and sac-sliding)",
    )
    p.add_argument(
        "--frame-stack",
        type=int,
        dest="frame_stack",
        help="recent decisions the policy sees (memory; default 1)",
    )
    p.add_argument(
        "--tuned-on-suite", dest="tuned_on_suite", metavar="VERSION",
        help="the benchmark suite whose tasks guided this configuration (recorded in meta.json)",
    )  # fmt: skip
    p.add_argument("--adversary", metavar="BUDGET",
                   help="train against attackers that keep learning within this budget (paper, "
                   "injection, full): rounds of attacker and defender training, as RARL")  # fmt: skip
    p.add_argument("--config", help="YAML file of TrainConfig fields (unknown keys rejected)")
    p.add_argument("--out", help="run directory (default runs/<scenario>__<algo>__<seed>__<time>)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def train_from_args(args: argparse.Namespace) -> int:
    from training.adversarial import CONFIG, train_adversarial
    from training.train import train

    flags = {k: getattr(args, k) for k in ("algo", "scenario", "timesteps", "n_envs", "seed", "mode",
                                           "residual", "residual_scale", "decision_interval",
                                           "frame_stack", "tuned_on_suite", "adversary")}  # fmt: skip
    if args.resume:
        if args.config or args.out:
            raise ValueError("--resume DIR continues the run in DIR with its own config.yaml; "
                             "--config and --out cannot be combined with it")  # fmt: skip
        run = Path(args.resume)
        if not (run / "config.yaml").exists():
            raise FileNotFoundError(
                f"cannot resume: {run / 'config.yaml'} does not exist ({run} is not a run "
                "directory written by `mas-envs train`)"
            )
        if (run / CONFIG).exists():  # an adversarial training: its whole configuration
            cfg = TrainConfig.from_yaml(run / CONFIG).updated(**flags)
            result = train_adversarial(cfg, run, resume=True, progress_bar=not args.no_progress)
            return _exit_status(result.stopped_by)
        cfg = TrainConfig.from_run(run / "config.yaml").updated(**flags)
        result = train(cfg, run, resume=True, progress_bar=not args.no_progress)
        return _exit_status(result.stopped_by)
    data = TrainConfig.yaml_data(args.config) if args.config else {}
    cfg = TrainConfig.from_dict({**data, **{k: v for k, v in flags.items() if v is not None}})
    out = (
        args.out
        or f"runs/{Path(str(cfg.scenario)).stem}__{cfg.algo}__{cfg.seed}__{int(time.time())}"
    )
    run = train_adversarial if cfg.adversary is not None else train
    result = run(cfg, out, progress_bar=not args.no_progress)
    return _exit_status(result.stopped_by)


def _exit_status(stopped_by: str | None) -> int:
    """0, or the shell's 128 + signal number when a signal ended training (after saving)."""
    return 0 if stopped_by is None else 128 + int(getattr(signal, stopped_by))
