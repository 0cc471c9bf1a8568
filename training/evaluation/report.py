"""The learned-vs-analytic report: aggregates over training seeds with the interquartile mean
and stratified-bootstrap confidence intervals (Agarwal et al. 2021, the method of ``rliable``),
learning curves and training cost, from training runs and one ``mas-envs compare`` output.

    mas-envs report --runs runs/experiment --compare results/experiment \\
        --out docs/figures/experiment

Runs are directories ``<method>-s<seed>`` (``ppo-s0``, ``residual-ppo-s3``, …); the compare
output must hold them as policies. Per method and scenario the score matrix is
``(training seeds × evaluation seeds)``; the IQM is the mean of its middle 50 % of entries and
the CI resamples training seeds with replacement independently for every evaluation seed
(stratified bootstrap). An analytic controller has one "run" (it is deterministic), so its CI
resamples evaluation seeds instead — the spread there is over initial states only.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

_RUN = re.compile(r"^(?P<method>.+)-s(?P<seed>\d+)$")


from mas_envs.files import atomic_write, write_json  # noqa: E402
from training.evaluation.stats import iqm, stratified_bootstrap_ci  # noqa: E402, F401


# ---------------------------------------------------------------------------------- inputs
def score_matrices(results: dict, metric: str) -> dict[str, dict[str, np.ndarray]]:
    """``{scenario: {method: (runs, eval seeds)}}`` from a compare ``results.json``; learned
    policies named ``algo:<method>-s<seed>`` are grouped by method."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for scen, entry in results["scenarios"].items():
        rows: dict[str, list[list[float]]] = {}
        for name, m in entry["controllers"].items():
            if "skipped" in m:
                continue
            run = name.split(":", 1)[1] if ":" in name else None
            match = _RUN.match(run) if run else None
            method = match["method"] if match else name
            rows.setdefault(method, []).append([float(v) for v in m[metric]["per_seed"]])
        out[scen] = {k: np.array(v) for k, v in rows.items()}
    return out


def load_curves(runs_dir: Path) -> dict[str, list[dict[str, np.ndarray]]]:
    """``{method: [per run {"timesteps", "wall_s", "sse"}]}`` from each run's ``eval.jsonl``."""
    curves: dict[str, list[dict[str, np.ndarray]]] = {}
    for run in sorted(p for p in runs_dir.iterdir() if p.is_dir()):
        match = _RUN.match(run.name)
        log = run / "eval.jsonl"
        if not match or not log.exists():
            continue
        recs = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
        curves.setdefault(match["method"], []).append(
            {k: np.array([r[src] for r in recs], float) for k, src in
             (("timesteps", "timesteps"), ("wall_s", "wall_s"), ("sse", "steady_state_error"))}
        )  # fmt: skip
    return curves


def training_cost(runs_dir: Path) -> dict[str, dict[str, float]]:
    """Per method: mean wall time (s) and decisions (SB3 timesteps) per run, and decisions/s."""
    cost: dict[str, list[tuple[float, float]]] = {}
    for run in sorted(p for p in runs_dir.iterdir() if p.is_dir()):
        match = _RUN.match(run.name)
        log = run / "train_log.jsonl"
        if not match or not log.exists():
            continue
        lines = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
        wall = sum(r["wall_s"] for r in lines)
        cost.setdefault(match["method"], []).append((wall, lines[-1]["timesteps"]))
    return {
        m: {
            "runs": len(v),
            "wall_s": float(np.mean([w for w, _ in v])),
            "timesteps": float(np.mean([t for _, t in v])),
            "decisions_per_s": float(np.mean([t / w for w, t in v])),
        }
        for m, v in cost.items()
    }


# ---------------------------------------------------------------------------------- outputs
def aggregate(results: dict, metrics=("steady_state_error", "settling_time", "control_effort")):
    """``{scenario: {method: {metric: {"iqm", "ci", "runs", "diverged"}}}}``."""
    table: dict[str, dict[str, dict[str, Any]]] = {}
    div = score_matrices(results, "diverged")
    for metric in metrics:
        for scen, methods in score_matrices(results, metric).items():
            for method, s in methods.items():
                lo, hi = stratified_bootstrap_ci(s)
                cell = table.setdefault(scen, {}).setdefault(method, {"runs": s.shape[0]})
                cell[metric] = {"iqm": iqm(s), "ci": [lo, hi]}
                cell["diverged"] = float(np.mean(div[scen][method]))
    return table


def _fmt(cell: dict, digits: int) -> str:
    v, (lo, hi) = cell["iqm"], cell["ci"]
    if not np.isfinite(v):
        return "inf"
    hi_s = "inf" if not np.isfinite(hi) else f"{hi:.{digits}f}"
    return f"{v:.{digits}f} [{lo:.{digits}f}, {hi_s}]"


def markdown(table: dict, cost: dict) -> str:
    lines = [
        "IQM [95 % stratified-bootstrap CI] over training seeds × evaluation seeds 0–9 (random "
        "initial states); analytic controllers: one deterministic run, CI over evaluation seeds.",
        "",
    ]
    for scen, methods in table.items():
        lines += [f"### {scen}", "", "| method | runs | SSE | settling time (s) | control effort "
                  "| diverged |", "|---|---|---|---|---|---|"]  # fmt: skip
        for method, c in sorted(methods.items(), key=lambda kv: kv[1]["steady_state_error"]["iqm"]):
            lines.append(
                f"| {method} | {c['runs']} | {_fmt(c['steady_state_error'], 3)} | "
                f"{_fmt(c['settling_time'], 2)} | {_fmt(c['control_effort'], 1)} | "
                f"{100 * c['diverged']:.0f} % |"
            )
        lines.append("")
    if cost:
        lines += ["### training cost (this machine)", "",
                  "| method | runs | wall time per run (s) | decisions per run | decisions/s |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for m, c in cost.items():
            lines.append(
                f"| {m} | {c['runs']} | {c['wall_s']:.0f} | {c['timesteps']:,.0f} | "
                f"{c['decisions_per_s']:,.0f} |"
            )
        lines.append("")
    return "\n".join(lines)


def switch_metrics(compare_dir: Path, scenario: str = "direction-switch", t_switch: float = 10.0,
                   delta: float = 0.1) -> dict[str, dict[str, float]]:  # fmt: skip
    """Per policy on ``scenario``: peak |e| after the switch (max over followers and seeds of
    max_{t >= t_switch} |e|) and recovery time (median over seeds of the time after the switch
    until every follower's |e| stays within ``delta``; inf if never), from compare's runs."""
    from training.evaluation.metrics import settling_time
    from training.evaluation.rollout import Rollout

    out = {}
    for f in sorted((compare_dir / "runs").glob(f"{scenario}__*.npz")):
        run = Rollout.load(f)
        after = run.t >= t_switch
        err = np.abs(run.error[..., after])  # (S, N, T')
        err = np.where(np.isfinite(err), err, np.inf)
        t = run.t[after]
        # every follower back in the band = the worst follower settled (docs/model.md §7)
        st = settling_time(t, err.max(axis=1), delta)  # (S,)
        rec = np.where(st == t[0], 0.0, st - t_switch)  # inside from the switch on: 0
        out[run.policy] = {"peak_error": float(err.max()), "recovery_s": float(np.median(rec)),
                           "recovered": int(np.isfinite(rec).sum()), "seeds": len(rec)}  # fmt: skip
    return out


def plot_curves(curves: dict, out: Path) -> list[Path]:
    """Evaluation SSE against steps and against wall time: mean over training seeds with a
    95 % bootstrap band, one PNG each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for x_key, label in (("timesteps", "decisions (SB3 timesteps)"), ("wall_s", "wall time (s)")):
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for method, runs in curves.items():
            top = min(r[x_key][-1] for r in runs)
            grid = np.linspace(min(r[x_key][0] for r in runs), top, 50)
            ys = np.array([np.interp(grid, r[x_key], r["sse"]) for r in runs])
            mean = ys.mean(axis=0)
            rng = np.random.default_rng(0)
            boots = np.array(
                [ys[rng.integers(0, len(ys), len(ys))].mean(axis=0) for _ in range(1000)]
            )
            lo, hi = np.percentile(boots, [2.5, 97.5], axis=0)
            ax.plot(grid, mean, label=f"{method} ({len(runs)} seeds)")
            ax.fill_between(grid, lo, hi, alpha=0.2)
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("evaluation SSE (4 seeds, training eval scenario)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"learning_curve_{x_key}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def add_report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", required=True, type=Path,
                   help="folder of <method>-s<seed> training runs")  # fmt: skip
    p.add_argument("--compare", required=True, type=Path,
                   help="a mas-envs compare output folder holding those runs as policies")  # fmt: skip
    p.add_argument("--out", required=True, type=Path,
                   help="folder for aggregate.md, aggregate.json and the learning curves")  # fmt: skip


def report(runs: Path, compare: Path, out: Path) -> dict:
    """Write ``out/aggregate.{md,json}`` and the learning curves; returns the aggregate."""
    results_file = compare / "results.json"
    if not results_file.exists():
        raise FileNotFoundError(f"{results_file}: no such file (is {compare} a compare output?)")
    if not runs.is_dir():
        raise FileNotFoundError(f"{runs}: no such folder of training runs")
    results = json.loads(results_file.read_text())
    out.mkdir(parents=True, exist_ok=True)
    table = aggregate(results)
    cost = training_cost(runs)
    payload = {"table": table, "cost": cost}
    atomic_write(out / "aggregate.md", lambda p: p.write_text(markdown(table, cost)))
    sw = switch_metrics(compare)
    payload["direction_switch"] = sw
    write_json(out / "aggregate.json", payload, indent=2, newline=False)
    lines = ["", "### direction-switch: after the switch at t = 10 s", "",
             "| policy | peak |e| after the switch | recovery time (median, s) | recovered |",
             "|---|---|---|---|"]  # fmt: skip
    for name, m in sorted(sw.items(), key=lambda kv: kv[1]["peak_error"]):
        lines.append(f"| {name} | {m['peak_error']:.3g} | {m['recovery_s']:.2f} | "
                     f"{m['recovered']}/{m['seeds']} |")  # fmt: skip
    with (out / "aggregate.md").open("a") as f:
        f.write("\n".join(lines) + "\n")
    plot_curves(load_curves(runs), out)
    return payload


def report_from_args(args: argparse.Namespace) -> int:
    report(args.runs, args.compare, args.out)
    print(f"wrote {args.out / 'aggregate.md'}, aggregate.json and learning curves")
    return 0
