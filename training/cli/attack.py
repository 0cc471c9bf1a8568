"""``mas-envs attack``: its arguments and the command, which runs :func:`training.attack.attack`."""

from __future__ import annotations

import argparse

from mas_envs.adversary.budget import BUDGETS


def add_attack_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--defender", required=True,
                   help="the policy attacked: a controller name, a run directory or "
                   "package.module:function (what compare --policy accepts)")  # fmt: skip
    p.add_argument("--budget", required=True, metavar="|".join(BUDGETS),
                   help="the attacker's bounds: paper (sensor deception 0.1), injection (+ "
                   "control-channel injection 2), full (+ DoS duty 0.2)")  # fmt: skip
    p.add_argument("--scenario", default="paper-fault-attack",
                   help="the scenario attacked, with random initial states (default "
                   "paper-fault-attack; its faults stay, its attacks on the attacker's channels "
                   "are replaced)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0,
                   help="seeds the attacker's training and picks the evaluation seeds "
                   "10000 + 1000·seed + j (default 0)")  # fmt: skip
    p.add_argument("--timesteps", type=int,
                   help="attacker agent-steps to train for (default 2,000,000, about 1.5 min "
                   "on one core against an analytic law)")  # fmt: skip
    p.add_argument("--eval-seeds", type=int, default=16, dest="eval_seeds",
                   help="evaluation episodes per attack (default 16)")  # fmt: skip
    p.add_argument("--objective", choices=["steady", "tracking", "reward", "peak"],
                   default="peak",
                   help="what the attacker is paid: the team's steady-state error itself, the "
                   "peak |e_i| from t = 10 s on (peak, default), the defenders' tracking cost "
                   "from t = 10 s on (steady: the worst-case table's attacker), over the whole "
                   "episode (tracking), or their whole reward, effort and rate terms included "
                   "(reward)")  # fmt: skip
    p.add_argument("--no-clock", action="store_true", dest="no_clock",
                   help="the attacker's policy reads the observation alone (by default it also "
                   "reads sin and cos of 2π f t at the scripted grid's frequencies, 0.05 … 2 Hz, "
                   "so that a periodic attack is a simple function of its input)")  # fmt: skip
    p.add_argument("--base", metavar="both|strongest|none|NAME", default="both",
                   help="both (default): train one attacker from scratch and one as a "
                   "correction of the strongest scripted attack (its action added to the "
                   "attack's, clipped), keep the strongest checkpoint of the two (implies "
                   "--keep-best); strongest: the correction alone; NAME: a correction of that "
                   "scripted attack (see scripted.json); none: from scratch alone")  # fmt: skip
    p.add_argument("--keep-best", action="store_true", dest="keep_best",
                   help="the attacker is the strongest checkpoint of its training (the "
                   "untrained one included), chosen on seeds 1000-1007 against the defender; "
                   "the training run goes to OUT/attacker-training")  # fmt: skip
    p.add_argument("--out", required=True,
                   help="output folder: new, empty or an earlier attack's with the same "
                   "arguments (which is resumed)")  # fmt: skip
    p.add_argument("--no-figures", action="store_true", help="skip attack.png")
    p.add_argument("--no-progress", action="store_true", help="no progress output")


def attack_from_args(args: argparse.Namespace) -> int:
    from training.attack import attack
    from training.scripted_attacks import FREQUENCIES

    res = attack(args.defender, args.budget, args.out, seed=args.seed, timesteps=args.timesteps,
                 scenario=args.scenario, n_eval=args.eval_seeds, objective=args.objective,
                 progress=not args.no_progress, figures=not args.no_figures,
                 clock=None if args.no_clock else FREQUENCIES,
                 base=None if args.base == "none" else args.base,
                 keep_best=args.keep_best)  # fmt: skip
    none, strong, learned = (res[k]["steady_state_error"]["median"]
                             for k in ("no_attack", "strongest_scripted", "learned"))  # fmt: skip
    print(f"{args.defender} · budget {args.budget}: median team SSE {none:.3g} with no attack, "
          f"{strong:.3g} under {res['strongest_scripted']['name']}, {learned:.3g} under the "
          f"learned attacker; wrote {args.out}/attack.json")  # fmt: skip
    return 0
