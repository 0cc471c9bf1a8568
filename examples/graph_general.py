"""The graph-general policy against the paper's law on graphs it never saw, N = 4 … 256.

    python examples/graph_general.py [--runs examples/runs/graph-general ...] [--seeds 8]

Every cell is ``paper-fault-attack`` (the paper's faults from t = 0 and its deception on
10–18 s) in graph mode with the ``local`` observation (docs/model.md §5.3), random start
states, evaluation seeds 0…K-1, on a directed ring (the leader pinned to follower 1), a random
2-regular digraph (one pinned follower) and an Erdős–Rényi digraph of mean in-degree 6
(``p = 6/(N-1)``, ``max(1, N/16)`` pinned followers; sparser draws of 128 or more followers
leave some follower without a path from the leader), graph seed 1. The policies were trained on 8 followers
(``examples/scenarios/graph-general.yaml``); their runs are loaded on each N unchanged. The
figure is the team steady-state error (max over followers of max |e_i| on t ≥ 10 s, docs/model.md
§7), median over seeds, against N; a diverged episode counts as diverged, not as a number.

Writes ``benchmarks/results/graph_general.json`` and ``docs/figures/graph/sse_vs_n.png``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import mas_envs
from training import load_policy
from training.evaluation.metrics import steady_state_error
from training.evaluation.rollout import rollout

NS = (4, 8, 16, 32, 64, 128, 256)
TOPOLOGIES = ("ring", "random-regular", "erdos-renyi")
ROOT = Path(__file__).resolve().parent.parent


def scenario(n: int, topology: str):
    graph = {"mode": "graph", "topology": topology, "observation": "local"}
    if topology == "random-regular":
        graph |= {"degree": 2, "seed": 1}
    elif topology == "erdos-renyi":
        graph |= {"p": min(1.0, 6.0 / (n - 1)), "seed": 1, "pinned": max(1, n // 16)}
    return mas_envs.make_scenario("paper-fault-attack", n_agents=n, random_init=True, graph=graph)


def cell(policy, n: int, topology: str, seeds: int) -> dict:
    run = rollout(policy, scenario(n, topology), seeds, record_estimates=False)
    sse = steady_state_error(run.t, run.error).max(axis=-1)  # the team's: max over followers
    finite = np.isfinite(sse)
    return shown({"median_sse": float(np.median(sse)) if finite.all() else None,
                  "per_seed": [float(x) if np.isfinite(x) else None for x in sse],
                  "diverged": int((~finite).sum())})  # fmt: skip


def shown(c: dict) -> dict:
    """``c`` with ``shown``, the cell as the docs print it: the median SSE, or how many seeds
    diverged."""
    n = len(c["per_seed"])
    c["shown"] = f"diverged {c['diverged']}/{n}" if c["diverged"] else f"{c['median_sse']:.2f}"
    return c


def figure(result: dict, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.5, 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(TOPOLOGIES), sharey=True)
    for ax, topo in zip(axes, TOPOLOGIES):
        for method, cells in result["methods"].items():
            rows = cells[topo]
            ns = [int(n) for n in rows]
            sse = [rows[str(n)]["median_sse"] for n in ns]
            ok = [s is not None for s in sse]
            y = [s if o else np.nan for s, o in zip(sse, ok)]  # a divergence breaks the line
            line = ax.plot(ns, y, "o-", label=method)[0]
            div = [n for n, o in zip(ns, ok) if not o]
            if div:
                ax.plot(div, [3.0] * len(div), "x", color=line.get_color(), ms=9)
        ax.set_xscale("log", base=2)
        ax.set_title(topo)
        ax.set_xlabel("followers N")
        ax.axhline(3.0, color="0.8", lw=0.8)
    axes[0].set_ylabel("team SSE (median over seeds)\n× : some seed diverged")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", nargs="+", default=["examples/runs/graph-general"])
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--ns", default=",".join(map(str, NS)))
    p.add_argument("--json", default=str(ROOT / "benchmarks/results/graph_general.json"))
    p.add_argument("--figure", default=str(ROOT / "docs/figures/graph/sse_vs_n.png"))
    p.add_argument("--replot", action="store_true", help="only redraw the figure from --json")
    args = p.parse_args(argv)
    if args.replot:
        figure(json.loads(Path(args.json).read_text()), Path(args.figure))
        return 0
    ns = [int(n) for n in args.ns.split(",")]
    methods = {"adaptive-fuzzy": "adaptive-fuzzy"}
    methods |= {Path(r).name: load_policy(r) for r in args.runs}
    result = {"seeds": args.seeds, "scenario": "paper-fault-attack, graph mode, local observation",
              "runs": args.runs, "methods": {}}  # fmt: skip
    for name, pol in methods.items():
        result["methods"][name] = {}
        for topo in TOPOLOGIES:
            result["methods"][name][topo] = {}
            for n in ns:
                t0 = time.perf_counter()
                c = cell(pol, n, topo, args.seeds)
                result["methods"][name][topo][str(n)] = c
                print(
                    f"{name:24s} {topo:15s} N = {n:4d}  SSE {c['shown']}  "
                    f"({time.perf_counter() - t0:.0f} s)",
                    flush=True,
                )
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    figure(result, Path(args.figure))
    print(f"wrote {args.json} and {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
