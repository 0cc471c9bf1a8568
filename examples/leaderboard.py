"""Regenerate one suite's part of docs/leaderboard.md: every analytic controller and every
committed learned run, scored on the suite with ``mas-envs benchmark --graded``, sorted by
score, with training cost. v1: the binary table, then the graded one; v2: the graded score
with its three tracks, then every task's graded score. Each suite's part sits between its own
markers in the page; the other suite's part is left as it is.

    python examples/leaderboard.py [--suite v1|v2] [--out results/leaderboard] [--doc docs/leaderboard.md]

Learned runs are the directories under ``examples/runs/`` (each a run ``mas-envs train``
wrote); their training cost is read from their ``train_log.jsonl`` and ``meta.json``. The
graded scorecard, with each task's separation (:func:`separation`), is written to
``benchmarks/results/leaderboard_graded.json`` (``--results``), which the graded table quotes.
The benchmark resumes: a re-run scores only what is not in ``--out`` yet.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _meta(run: Path) -> dict:
    return json.loads((run / "meta.json").read_text()) if (run / "meta.json").exists() else {}


def training_cost(run: Path) -> str:
    log = run / "train_log.jsonl"
    meta = _meta(run)
    wall = 0.0
    if log.exists():
        wall = sum(json.loads(x).get("wall_s", 0.0) for x in log.read_text().splitlines() if x)
    steps = meta.get("num_timesteps")
    if not steps and meta.get("frames"):  # an exported TorchRL/BenchMARL actor's meta.json
        return f"{meta['frames']:,} decisions, {meta.get('wall_s', 0.0) / 60:.1f} min"
    return f"{steps:,} steps, {wall / 60:.1f} min" if steps else "—"


def label(run: Path) -> str:
    """The run's name, with its algorithm when that is not PPO (``config.yaml``'s ``algo``)."""
    cfg = run / "config.yaml"
    if not cfg.exists() and _meta(run).get("algorithm"):  # an exported BenchMARL actor
        return f"{run.name} (BenchMARL `{_meta(run)['algorithm']}`)"
    lines = cfg.read_text().splitlines() if cfg.exists() else []
    algo = next((x.split(":", 1)[1].strip() for x in lines if x.startswith("algo:")), "ppo")
    return run.name if algo in ("ppo", "recurrent-ppo") else f"{run.name} (`{algo}`)"


def tuned_on(run: Path) -> str:
    """The suite a run's configuration was tuned on (``meta.json``, ``--tuned-on-suite``)."""
    return (_meta(run).get("tuned_on_suite") or {}).get("suite", "—")


#: a task separates methods when its graded scores differ by at least this much
SEPARATION = 0.1

#: the paragraph under the tables: which runs saw the suite while they were configured
TUNED_NOTE = """**Runs tuned on the suite.** `sac-s0` is a `sac-sliding` run (SAC with the sliding term in the
actor's loss, [SAC and TD3](offpolicy.md)) and the only run whose `meta.json` records
`tuned_on_suite: v1` (its parameters were chosen on `paper-fault-attack` evaluations, a suite
task), so its score is not a held-out result. The configurations of `robust`,
`robust-dos-half` and `robust-dos-half-memory` were chosen on the robustness maps of
[robustness](robustness.md), of which the suite's three map tasks are coarse versions; their
`meta.json` records no suite. Every other learned run is plain PPO, residual PPO or the
recurrent `direction-aware` residual ([experiments](experiments.md))."""


def separation(card: dict, gcard: dict, floor: str = "zero") -> dict:
    """Per task, how far the graded score separates the methods that run on it (the floor
    controller, 0 by construction, and methods that cannot run there left out): ``spread``, the best minus the worst task score; ``tied_spread``,
    the largest spread among methods whose binary success rates on the task are equal (what
    the graded score tells apart that the binary one cannot); ``separates``: ``spread`` is at
    least :data:`SEPARATION`."""
    out = {}
    for task in next(iter(gcard["methods"].values()))["tasks"]:
        # the methods that run on the task (one that cannot scores 0 there by rule)
        names = [n for n, m in gcard["methods"].items()
                 if n != floor and "error" not in m["tasks"][task]]  # fmt: skip
        score = {n: gcard["methods"][n]["tasks"][task]["score"] for n in names}
        ties: dict[float, list[float]] = {}
        for n in names:
            ties.setdefault(card["methods"][n]["tasks"][task]["success_rate"], []).append(score[n])
        best, worst = max(score, key=score.get), min(score, key=score.get)
        spread = score[best] - score[worst]
        out[task] = {"spread": spread, "best": best, "worst": worst,
                     "tied_spread": max(max(v) - min(v) for v in ties.values()),
                     "separates": spread >= SEPARATION}  # fmt: skip
    return out


def _relative(source: str) -> str:
    path = Path(source)
    return (
        path.relative_to(ROOT).as_posix() if path.is_absolute() and ROOT in path.parents else source
    )


def _q(file: str, key: str, spec: str = ".3f") -> str:
    return f'{{{{ results("{file}", "{key}", "{spec}") }}}}'


def _score_cells(file: str, k: str, m: dict) -> tuple[str, str]:
    """A method's graded score with its CI, and its probability of improvement over the next
    method with its CI ("—" for the last), as placeholders into ``file``."""
    score = (
        f"{_q(file, k + '.score')} [{_q(file, k + '.score_ci.0')}, {_q(file, k + '.score_ci.1')}]"
    )
    if "improvement_over_next" not in m:
        return score, "—"
    i = k + ".improvement_over_next"
    return score, (f"{_q(file, i + '.probability', '.2f')} [{_q(file, i + '.ci.0', '.2f')}, "
                   f"{_q(file, i + '.ci.1', '.2f')}]")  # fmt: skip


def graded_lines(gcard: dict, file: str, labels: dict[str, str]) -> list[str]:
    """The graded table: every figure a placeholder into ``file`` (docs/hooks/results.py)."""
    tasks = list(next(iter(gcard["methods"].values()))["tasks"])
    lines = [
        "| rank | method | graded score [95 % CI] | P(> next) [95 % CI] | "
        + " | ".join(tasks)
        + " |",
        "|" + "---|" * (len(tasks) + 4),
    ]
    for rank, (name, m) in enumerate(gcard["methods"].items(), 1):
        k = f"methods.{name}"
        score, poi = _score_cells(file, k, m)
        if "improvement_over_next" in m:
            poi += f" over {m['improvement_over_next']['method']}"
        cells = " | ".join(_q(file, f"{k}.tasks.{t}.score", ".2f") for t in tasks)
        lines.append(f"| {rank} | {labels.get(name, name)} | {score} | {poi} | {cells} |")
    return lines


#: the markers around each suite's generated part of docs/leaderboard.md
BLOCK = ("<!-- suite {v}: generated by python examples/leaderboard.py --suite {v} -->",
         "<!-- end of suite {v} -->")  # fmt: skip


def replace_block(doc: Path, version: str, text: str) -> None:
    """Write ``text`` as suite ``version``'s part of ``doc`` (between its markers; appended
    after the title when the doc has none yet), leaving the other suites' parts as they are."""
    start, end = (m.format(v=version) for m in BLOCK)
    old = doc.read_text() if doc.exists() else "# Leaderboard\n"
    block = f"{start}\n{text.rstrip()}\n{end}"
    if start in old and end in old:
        head, rest = old.split(start, 1)
        new = head + block + rest.split(end, 1)[1]
    else:
        title, _, body = old.partition("\n")
        new = f"{title}\n\n{block}\n{body}"
    doc.write_text(new)


#: the tracks of suite v2 (docs/benchmark.md): task kinds -> column
TRACKS = {"core": ("scenario", "map", "held-out"), "adversarial": ("adversarial",),
          "distributed": ("distributed",)}  # fmt: skip


def tracks(gcard: dict, suite) -> None:
    """Each method's mean graded score over the tasks of each track, in place (``tracks``)."""
    for m in gcard["methods"].values():
        m["tracks"] = {
            track: sum(m["tasks"][t.name]["score"] for t in suite.tasks if t.kind in kinds)
            / sum(1 for t in suite.tasks if t.kind in kinds)
            for track, kinds in TRACKS.items()
        }


def v2_lines(card: dict, gcard: dict, file: str, labels, cost, tuned) -> list[str]:
    """Suite v2's part of the leaderboard: the graded score with its CI, the probability of
    improvement, the three tracks, training cost; then every task's graded score."""
    lines = [
        "## Suite v2",
        "",
        f"Every analytic controller and every committed learned run, scored with `mas-envs "
        f"benchmark --suite v2 --graded` (hash `{card['suite_hash'][:16]}…`, "
        "[benchmark](benchmark.md#suite-v2)). Score: the graded episode score (1 at SSE 0.05 "
        "and settling in 1 s, 0 at the zero controller's level or on divergence) averaged over "
        "each task's episodes, then over the 16 tasks with equal weight, with its 95 % "
        "stratified-bootstrap CI. Tracks: *core*, the 11 tasks of v1 on new seeds; "
        "*adversarial*, the worst of 15 committed attackers at the `paper` and `full` "
        "budgets; *distributed*, graph mode on 16 and 64 followers, one of them switching. "
        "Regenerate with `python examples/leaderboard.py --suite v2 --out DIR` (a re-run "
        "scores only what DIR does not hold yet; the cost is in "
        "[benchmark](benchmark.md#suite-v2-suite-v2-graded)).",
        "",
        "| rank | method | kind | v2 score [95 % CI] | P(> next) [95 % CI] | core | adversarial "
        "| distributed | training cost | tuned on |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for rank, (name, m) in enumerate(gcard["methods"].items(), 1):
        k = f"methods.{name}"
        score, poi = _score_cells(file, k, m)
        tr = " | ".join(_q(file, f"{k}.tracks.{t}") for t in TRACKS)
        kind = "learned" if m["kind"] == "policy" else "analytic"
        lines.append(f"| {rank} | {labels.get(name, name)} | {kind} | {score} | {poi} | {tr} | "
                     f"{cost.get(name, '—')} | {tuned.get(name, '—')} |")  # fmt: skip
    lines += ["", "Every task's graded score:", "", *graded_lines(gcard, file, labels), ""]
    return lines


def main(argv: list[str] | None = None) -> int:
    import controllers
    from mas_envs.files import write_json
    from training.attack import attack_tools
    from training.cli.policies import policy_method
    from training.evaluation.benchmark import benchmark, cannot_run_suite

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="v1")
    p.add_argument("--out", default="results/leaderboard")
    p.add_argument("--doc", default=str(ROOT / "docs" / "leaderboard.md"))
    p.add_argument(
        "--results", default=str(ROOT / "benchmarks" / "results" / "leaderboard_graded.json")
    )
    args = p.parse_args(argv)
    if args.suite != "v1" and args.results == p.get_default("results"):
        args.results = str(ROOT / "benchmarks" / "results" / f"leaderboard_{args.suite}.json")
    runs = sorted(d for d in (ROOT / "examples" / "runs").iterdir()
                  if (d / "model.zip").exists() or (d / "actor.pt").exists())  # fmt: skip
    # a run that acts on an observation no task of the suite has is listed, not scored
    unscored = [r for r in runs if cannot_run_suite(policy_method(r), args.suite)]
    runs = [r for r in runs if r not in unscored]
    card = benchmark(controllers.list_controllers(), [policy_method(r) for r in runs], suite=args.suite,
                     out_dir=args.out, progress=False, graded=True,
                     attack_tools=attack_tools())  # fmt: skip
    gcard = json.loads((Path(args.out) / "graded.json").read_text())
    for m in gcard["methods"].values():
        m["runs"] = [_relative(r) for r in m["runs"]]
    gcard["separation_threshold"] = SEPARATION
    gcard["separation"] = separation(card, gcard)
    if args.suite == "v2":
        from training.evaluation.suite import get_suite

        tracks(gcard, get_suite("v2"))
    write_json(args.results, gcard)
    file = Path(args.results).name
    cost = {r.name: training_cost(r) for r in runs}
    tuned = {r.name: tuned_on(r) for r in runs}
    labels = {r.name: label(r) for r in runs}
    if args.suite == "v2":
        lines = v2_lines(card, gcard, file, labels, cost, tuned)
        replace_block(Path(args.doc), "v2", "\n".join(lines))
        print(f"wrote {args.doc} (suite v2) and {args.results}")
        return 0
    tasks = list(next(iter(card["methods"].values()))["tasks"])
    ref = gcard["reference"]
    lines = [
        f"## Suite {card['suite']} (frozen)",
        "",
        "Every analytic controller and every committed learned run (`examples/runs/`), scored",
        f"with `mas-envs benchmark --graded` on suite `{card['suite']}` (hash "
        f"`{card['suite_hash'][:16]}…`,",
        "[benchmark](benchmark.md)). Score: the success rate (no divergence, settling time ≤ 5 s,",
        "steady-state error ≤ 0.15; [model §12](model.md#12-robustness-sweeps-not-in-the-paper)) "
        "averaged over the suite's 11 tasks with",
        'equal weight, with its 95 % stratified-bootstrap CI. "Tuned on": the suite whose tasks',
        "guided the run's configuration (`mas-envs train --tuned-on-suite`, its `meta.json`).",
        "Regenerate with",
        "`python examples/leaderboard.py --suite v1 --out DIR` (a re-run scores only what DIR",
        "does not hold yet).",
        "",
        "| rank | method | kind | score [95 % CI] | training cost | tuned on | "
        + " | ".join(tasks)
        + " |",
        "|" + "---|" * (len(tasks) + 6),
    ]
    for rank, (name, m) in enumerate(card["methods"].items(), 1):
        lo, hi = m["score_ci"]
        kind = "learned" if m["kind"] == "policy" else "analytic"
        rates = " | ".join(f"{m['tasks'][t]['success_rate']:.2f}" for t in tasks)
        lines.append(f"| {rank} | {labels.get(name, name)} | {kind} | {m['score']:.3f} [{lo:.3f}, {hi:.3f}] | "
                     f"{cost.get(name, '—')} | {tuned.get(name, '—')} | {rates} |")  # fmt: skip
    lines += [
        "",
        "Score a new policy on the same suite: `mas-envs benchmark --controllers '' --policy "
        "RUN_DIR --out results/mine` (or `--policy package.module:function`; several training "
        "seeds of one method: `--policy NAME=RUN1,RUN2,...`).",
        "",
        "### Graded scores",
        "",
        "The same episodes, each scored in [0, 1] ([benchmark](benchmark.md#graded-score-graded)):",
        "the mean of two log-linear ramps, each 1 at the reference (steady-state error",
        f"{ref['steady_state_error']:g}, settling time {ref['settling_time']:g} s) and 0 at the "
        "task's zero-control level, and 0 if the",
        "episode diverged; a method's score is the mean over each task's",
        "episodes, then over the tasks, with its 95 % stratified-bootstrap CI. P(> next): the",
        "probability that an episode of the method scores higher than one of the next method,",
        "averaged over the tasks (rliable's probability of improvement), with its 95 % CI.",
        f"Figures: `benchmarks/results/{file}`, written by `python examples/leaderboard.py`.",
        "",
        *graded_lines(gcard, file, labels),
        "",
        TUNED_NOTE,
        "",
    ]
    if unscored:
        names = ", ".join(f"`{r.name}`" for r in unscored)
        lines[-1:-1] = [f"Not scored on {card['suite']}: {names}, whose observation layout no "
                        "task of the suite has (graph mode's `local` observation).", ""]  # fmt: skip
    replace_block(Path(args.doc), args.suite, "\n".join(lines))
    print(f"wrote {args.doc} (suite {args.suite}) and {args.results}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
