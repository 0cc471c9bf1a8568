"""The ``mas-envs`` command line: a thin layer over importable functions.

mas-envs simulate --scenario NAME [--policy zero|random|CONTROLLER] [--seed K] --out DIR
mas-envs compare [--scenario S ...] [--controllers a,b,...] [--seeds K] [--policy PATH ...] [--out DIR]
mas-envs sweep --scenario S --axis PATH=LO:HI:N [--axis PATH=v1,v2,...] [--controllers a,b] [--policy RUN ...] [--seeds K] --out DIR
mas-envs benchmark [--controllers a,b] [--policy RUN|module:function|NAME=RUN1,RUN2]... [--suite v1|v2] [--graded [--exploit]] --out DIR
mas-envs train [--algo ALGO] [--scenario S] [--timesteps N] ... [--out DIR]   (ALGO: training.config.ALGO_NAMES)
mas-envs attack --defender D --budget paper|injection|full [--seed S] [--timesteps T] --out DIR
mas-envs report --runs DIR --compare DIR --out DIR
mas-envs list
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import mas_envs
from mas_envs.config.validation import parse_yaml
from mas_envs.files import interrupts
from training.cli.attack import add_attack_arguments, attack_from_args
from training.cli.policies import parse_groups, policy_method
from training.cli.train import add_train_arguments, train_from_args
from training.evaluation.chunks import Thresholds
from training.evaluation.report import add_report_arguments, report_from_args
from training.evaluation.sweep import DEFAULT_CONTROLLERS as _SWEEP_DEFAULTS


def _simulate(args: argparse.Namespace) -> int:
    import mas_envs
    from training.evaluation.simulate import simulate

    scenario = mas_envs.make_scenario(args.scenario, **_overrides(args.set))
    paths = simulate(scenario, args.policy, args.seed, args.out)
    print(f"wrote trajectory {paths['trajectory']} and plot {paths['plot']}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from training.evaluation.compare import DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS, compare

    scenarios = args.scenario or list(DEFAULT_SCENARIOS)
    ctls = _controllers(args.controllers, DEFAULT_CONTROLLERS)
    overrides = _overrides(args.set)
    if args.random_init:
        overrides["random_init"] = True
    compare(scenarios, ctls, args.seeds, args.out, policies=_methods(args.policy), figures=not args.no_figures,
            progress=not args.no_progress, overrides=overrides or None,
            decision_interval=args.decision_interval)  # fmt: skip
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from training.evaluation.sweep import DEFAULT_CONTROLLERS, sweep

    ctls = _controllers(args.controllers, DEFAULT_CONTROLLERS)
    diff = tuple(args.diff.split(",")) if args.diff else None
    if diff is not None and len(diff) != 2:
        raise ValueError(f"--diff {args.diff!r}: give two methods, A,B")
    thr = Thresholds(st_max=args.st_max, sse_max=args.sse_max,
                     success_fraction=args.success_fraction)  # fmt: skip
    sweep(args.scenario, args.axis or [], ctls, _methods(args.policy), args.seeds, args.out,
          random_init=args.random_init, thresholds=thr, backend=args.backend,
          address=args.address, chunk_size=args.chunk_size, workers=args.workers, diff=diff,
          figures=not args.no_figures, progress=not args.no_progress)  # fmt: skip
    return 0


def _benchmark(args: argparse.Namespace) -> int:
    from training.evaluation.benchmark import DEFAULT_CONTROLLERS, benchmark

    ctls = _controllers(args.controllers, DEFAULT_CONTROLLERS)
    groups = [(name, [policy_method(r) for r in runs]) if name else policy_method(runs[0])
              for name, runs in parse_groups(args.policy or ())]  # fmt: skip
    from training.attack import attack_tools

    benchmark(ctls, groups, suite=args.suite, out_dir=args.out, progress=not args.no_progress,
              figures=not args.no_figures, graded=args.graded, exploit=args.exploit,
              attack_tools=attack_tools())  # fmt: skip
    return 0


def _controllers(text: str | None, defaults: Sequence[str]) -> list[str]:
    """``--controllers a,b,...`` as a list (``""``: none), or the command's defaults."""
    return [c for c in text.split(",") if c] if text is not None else list(defaults)


def _methods(specs: list[str] | None) -> list:
    """``--policy`` values as :class:`~training.evaluation.methods.Method` (loaded where they run)."""
    return [policy_method(s) for s in specs or ()]


def _overrides(items: list[str] | None) -> dict:
    """``--set PATH=VALUE`` items (VALUE read as YAML: numbers, lists, true/false)."""
    out = {}
    for item in items or ():
        path, sep, text = item.partition("=")
        if not sep or not path:
            raise ValueError(
                f"--set {item!r} is not of the form PATH=VALUE (e.g. faults.gain[0].value=0.4)"
            )
        out[path.strip()] = parse_yaml(text, f"--set {item!r}: the value")
    return out


def _list(args: argparse.Namespace) -> int:
    import controllers
    import mas_envs

    print("scenarios:  ", ", ".join(mas_envs.list_scenarios()))
    print("controllers:", ", ".join(controllers.list_controllers()))
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (exit status 2, as argparse's)."""

    def error(self, message: str):
        msg = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {msg} (see {self.prog} --help)\n")


_THRESHOLDS = Thresholds()  # the defaults of --st-max, --sse-max, --success-fraction


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mas-envs", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {mas_envs.__version__}")
    sub = p.add_subparsers(dest="command")

    s = sub.add_parser("simulate", help="run one episode and save the trajectory and a plot")
    s.add_argument(
        "--scenario",
        default="paper-fault-attack",
        help="preset name or YAML file (default %(default)s)",
    )
    s.add_argument("--policy", default="zero", help="zero, random or a controller name")
    s.add_argument("--seed", type=int, default=0, help="the episode's reset seed (default 0)")
    s.add_argument(
        "--set",
        action="append",
        metavar="PATH=VALUE",
        help="override a scenario field, e.g. attacks.sensor[0].amplitude=0.3",
    )
    s.add_argument(
        "--out", default="results/simulate",
        help="folder for trajectory.npz and trajectory.png (default %(default)s)",
    )  # fmt: skip
    s.set_defaults(func=_simulate)

    c = sub.add_parser(
        "compare", help="compare policies on scenarios (default: the paper's comparison)"
    )
    c.add_argument(
        "--scenario",
        action="append",
        help="repeatable (default: paper-nominal, paper-fault-attack)",
    )
    c.add_argument(
        "--controllers", default=None, help="comma-separated (default: all analytic controllers)"
    )
    c.add_argument("--seeds", type=int, default=10, help="seeds 0..K-1 (default 10)")
    c.add_argument(
        "--policy",
        action="append",
        help="a trained run directory, its model.zip, or package.module:function (repeatable)",
    )
    c.add_argument(
        "--out", default="results/compare",
        help="folder for results.json/.csv/.md, runs/ and figures/, replaced whole (default "
        "%(default)s)",
    )  # fmt: skip
    c.add_argument("--random-init", action="store_true", help="random initial states per seed")
    c.add_argument(
        "--set",
        action="append",
        metavar="PATH=VALUE",
        help="override a scenario field, e.g. faults.gain[0].value=0.4 (repeatable)",
    )
    c.add_argument(
        "--decision-interval", type=int, default=None, metavar="K",
        help="analytic controllers decide every K control steps (learned runs: their own rate)",
    )  # fmt: skip
    c.add_argument("--no-figures", action="store_true", help="write the data files only")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(func=_compare)

    w = sub.add_parser(
        "sweep", help="robustness maps: controllers over a grid of fault / attack severities"
    )
    w.add_argument("--scenario", default="paper-fault-attack", help="preset name or YAML file")
    w.add_argument(
        "--axis", action="append", metavar="PATH=LO:HI:N",
        help="a swept field: N values LO..HI, or PATH=v1,v2,... (repeatable; 1 axis: line "
        "plots, 2: maps, more: data files only)",
    )  # fmt: skip
    w.add_argument(
        "--controllers", default=None,
        help="comma-separated (default: " + ", ".join(_SWEEP_DEFAULTS) + '; "" for none)',
    )  # fmt: skip
    w.add_argument("--policy", action="append", help="a trained run (repeatable), as for compare")
    w.add_argument("--seeds", type=int, default=10, help="seeds 0..K-1 per cell (default 10)")
    w.add_argument("--random-init", action="store_true", help="random initial states per seed")
    w.add_argument("--st-max", type=float, default=_THRESHOLDS.st_max,
                   help="success: settling time <= (s)")  # fmt: skip
    w.add_argument("--sse-max", type=float, default=_THRESHOLDS.sse_max,
                   help="success: steady-state error <=")  # fmt: skip
    w.add_argument(
        "--success-fraction", type=float, default=_THRESHOLDS.success_fraction,
        help="a cell is in the success region when this share of seeds succeeds (0.9)",
    )  # fmt: skip
    w.add_argument("--diff", metavar="A,B", help="the difference map's two methods")
    w.add_argument(
        "--backend", choices=("local", "ray"), default="local",
        help="local: this machine's processes (see --workers); ray: Ray tasks (default local)",
    )  # fmt: skip
    w.add_argument("--address", help="Ray cluster address (backend ray; default: a local Ray)")
    w.add_argument(
        "--chunk-size", type=int, default=1024, help="episodes per batched core (default 1024)"
    )
    w.add_argument(
        "--workers", type=int, default=None,
        help="local processes (1: this one; default one per CPU when there is enough work)",
    )  # fmt: skip
    w.add_argument(
        "--out", default="results/sweep",
        help="folder for sweep.json/.csv, summary.md and the plots; an earlier sweep in it "
        "is continued (default %(default)s)",
    )  # fmt: skip
    w.add_argument("--no-figures", action="store_true", help="write the data files only")
    w.add_argument("--no-progress", action="store_true", help="no progress bar")
    w.set_defaults(func=_sweep)

    b = sub.add_parser(
        "benchmark", help="score methods on a frozen suite (docs/benchmark.md): scorecard.json"
    )
    b.add_argument(
        "--controllers", default=None, help='comma-separated (default: all; "" for none)'
    )
    b.add_argument(
        "--policy", action="append",
        help="a trained run, package.module:function, or NAME=RUN1,RUN2,... (runs of one method)",
    )  # fmt: skip
    b.add_argument("--suite", default="v1", help="the frozen suite's version: v1 (default) or "
                   "v2 (graded; adversarial and distributed tracks)")  # fmt: skip
    b.add_argument(
        "--out", default="results/benchmark",
        help="folder for scorecard.json, scorecard.md and scorecard.png (default %(default)s)",
    )  # fmt: skip
    b.add_argument(
        "--graded", action="store_true",
        help="also write graded.json and graded.md: every episode scored in [0, 1] from its "
        "steady-state error and settling time, with the probability of improvement between "
        "methods (docs/benchmark.md)",
    )  # fmt: skip
    b.add_argument(
        "--exploit", action="store_true",
        help="with --graded on v2: also train a fresh attacker (mas-envs attack, budget full) "
        "against each method and report its graded score beside the method's (minutes per "
        "method; OUT/exploit/)",
    )  # fmt: skip
    b.add_argument("--no-figures", action="store_true", help="no scorecard.png")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.set_defaults(func=_benchmark)

    t = sub.add_parser("train", help="train an RL agent with Stable-Baselines3")
    add_train_arguments(t)
    t.set_defaults(func=train_from_args)

    a = sub.add_parser(
        "attack", help="train an attacker against a defender within a budget; its worst case "
        "beside the scripted attacks",
    )  # fmt: skip
    add_attack_arguments(a)
    a.set_defaults(func=attack_from_args)

    r = sub.add_parser(
        "report", help="learned vs analytic over training seeds: IQM, bootstrap CIs, curves"
    )
    add_report_arguments(r)
    r.set_defaults(func=report_from_args)

    ls = sub.add_parser("list", help="list scenarios and controllers")
    ls.set_defaults(func=_list)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # `mas-envs` alone: the paper's comparison
        args = parser.parse_args(["compare", *(argv or [])])
    try:
        with interrupts():  # SIGTERM like Ctrl-C: clean up, keep earlier outputs
            return args.func(args)
    except KeyboardInterrupt as exc:
        how = str(exc) or "SIGINT"
        print(
            f"mas-envs {args.command}: interrupted ({how}); nothing was overwritten",
            file=sys.stderr,
        )
        return 130
    except (ValueError, KeyError, TypeError, OSError) as exc:
        print(f"mas-envs {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2


def _one_line(exc: BaseException) -> str:
    """The error's message on one line (an OS error names its file and the reason)."""
    if isinstance(exc, KeyError) and exc.args:
        msg = str(exc.args[0])
    elif isinstance(exc, OSError) and exc.strerror and not isinstance(exc, FileNotFoundError):
        msg = f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    else:
        msg = str(exc)
    return " ".join(msg.split())


if __name__ == "__main__":
    sys.exit(main())
