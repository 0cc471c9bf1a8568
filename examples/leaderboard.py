"""Regenerate docs/leaderboard.md: every analytic controller and every committed learned run,
scored on a benchmark suite with ``mas-envs benchmark``, sorted by score, with training cost.

    python examples/leaderboard.py [--suite v1] [--out results/leaderboard] [--doc docs/leaderboard.md]

Learned runs are the directories under ``examples/runs/`` (each a run ``mas-envs train``
wrote); their training cost is read from their ``train_log.jsonl`` and ``meta.json``. The
benchmark resumes: a re-run scores only what is not in ``--out`` yet.
"""

from __future__ import annotations

import argparse
import json
import time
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
    return f"{steps:,} steps, {wall / 60:.1f} min" if steps else "—"


def tuned_on(run: Path) -> str:
    """The suite a run's configuration was tuned on (``meta.json``, ``--tuned-on-suite``)."""
    return (_meta(run).get("tuned_on_suite") or {}).get("suite", "—")


def main(argv: list[str] | None = None) -> int:
    import controllers
    from training.cli.policies import policy_method
    from training.evaluation.benchmark import benchmark

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="v1")
    p.add_argument("--out", default="results/leaderboard")
    p.add_argument("--doc", default=str(ROOT / "docs" / "leaderboard.md"))
    args = p.parse_args(argv)
    runs = sorted(d for d in (ROOT / "examples" / "runs").iterdir() if (d / "model.zip").exists())
    t0 = time.perf_counter()
    card = benchmark(controllers.list_controllers(), [policy_method(r) for r in runs], suite=args.suite,
                     out_dir=args.out, progress=False)  # fmt: skip
    wall = time.perf_counter() - t0
    cost = {r.name: training_cost(r) for r in runs}
    tuned = {r.name: tuned_on(r) for r in runs}
    tasks = list(next(iter(card["methods"].values()))["tasks"])
    lines = [
        f"# Leaderboard: suite {card['suite']}",
        "",
        "Every analytic controller and every committed learned run (`examples/runs/`), scored",
        f"with `mas-envs benchmark` on suite `{card['suite']}` (hash `{card['suite_hash'][:16]}…`,",
        "docs/benchmark.md). Score: the success rate (no divergence, settling time ≤ 5 s,",
        "steady-state error ≤ 0.15; docs/model.md §12) averaged over the suite's 11 tasks with",
        'equal weight, with its 95 % stratified-bootstrap CI. "Tuned on": the suite whose tasks',
        "guided the run's configuration (`mas-envs train --tuned-on-suite`, its `meta.json`).",
        "Regenerate with",
        "`python examples/leaderboard.py` (this run: "
        f"{wall:.0f} s for {len(card['methods'])} methods on this machine's 2 cores).",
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
        lines.append(f"| {rank} | {name} | {kind} | {m['score']:.3f} [{lo:.3f}, {hi:.3f}] | "
                     f"{cost.get(name, '—')} | {tuned.get(name, '—')} | {rates} |")  # fmt: skip
    lines += [
        "",
        "Score a new policy on the same suite: `mas-envs benchmark --controllers '' --policy "
        "RUN_DIR --out results/mine` (or `--policy package.module:function`; several training "
        "seeds of one method: `--policy NAME=RUN1,RUN2,...`).",
        "",
    ]
    Path(args.doc).write_text("\n".join(lines))
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
