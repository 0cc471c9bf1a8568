"""The worst-case table of docs/adversary.md: every analytic law and every committed learned run,
attacked within each budget by ``mas-envs attack`` (a learned attacker beside the scripted
grid), on paper-fault-attack with random initial states.

    python examples/worst_case.py [--out examples/attacks] [--only DEFENDER ...]
                                  [--budgets paper,injection,full] [--sweep]

Each (defender, budget) is one ``mas-envs attack`` folder, ``OUT/<defender>-<budget>/``; a
run that is done is skipped, an interrupted one resumed, so the script can be stopped and run
again. The table (``benchmarks/results/worst_case.json``) is rewritten after every cell: per
cell the defenders' median team SSE with its bootstrap CI and the divergences with no attack,
under the strongest scripted attack and under the learned attacker. ``--sweep`` adds the
strongest scripted attack's SSE against the sensor bound Γ̄ (0.02 … 0.3, budget ``paper``'s
channels) for the defenders run (``benchmarks/results/gamma_sweep.json``) and the figure
``docs/figures/adversary/gamma_sweep.png``; ``--budgets ''`` runs the sweep alone.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mas_envs.adversary import AttackBudget  # noqa: E402
from mas_envs.files import write_json  # noqa: E402
from training.attack import attack, eval_seeds, summarise  # noqa: E402
from training.attacker import run_attack  # noqa: E402
from training.scripted_attacks import scripted_attacks  # noqa: E402

ANALYTIC = (
    "adaptive-fuzzy",
    "adaptive-fuzzy-nussbaum",
    "smc-paper",
    "conventional",
    "pd",
    "adaptive-fuzzy-predictive",
)
LEARNED = ("ppo-randomized-s0", "residual-ppo-s0", "sac-s0", "direction-aware", "robust",
           "robust-dos-half", "robust-dos-half-memory", "adversarial-defender",
           "benchmarl-mappo")  # fmt: skip
BUDGET_NAMES = ("paper", "injection", "full")
GAMMAS = (0.02, 0.05, 0.1, 0.2, 0.3)
TABLE = ROOT / "benchmarks" / "results" / "worst_case.json"
SWEEP = ROOT / "benchmarks" / "results" / "gamma_sweep.json"
SCENARIO = "paper-fault-attack"
#: the table's attacker (suite v2's pool): the ``steady`` game, from scratch, no clock features
TABLE_ATTACKER = {"objective": "steady", "clock": None, "base": None}


def defenders() -> dict[str, str]:
    out = {name: name for name in ANALYTIC}
    out.update({name: str(Path("examples") / "runs" / name) for name in LEARNED})
    return out


def _cell(res: dict) -> dict:
    def pick(s: dict) -> dict:
        sse = s["steady_state_error"]
        return {"sse_median": sse["median"], "sse_ci95": sse["ci95"], "sse_q25": sse["q25"],
                "sse_q75": sse["q75"], "diverged": s["diverged"],
                "team_return": s["team_return"]["mean"]}  # fmt: skip

    return {
        "no_attack": pick(res["no_attack"]),
        "scripted": {"name": res["strongest_scripted"]["name"], **pick(res["strongest_scripted"])},
        "learned": pick(res["learned"]),
        "learned_at_least_as_damaging": res["learned_at_least_as_damaging"],
        "attacker_timesteps": res["training"]["timesteps"],
    }


def _slim(run: Path) -> None:
    """Keep what the attacker run needs to load: drop checkpoints and TensorBoard logs."""
    for name in ("checkpoints", "tb"):
        shutil.rmtree(run / "attacker" / name, ignore_errors=True)


def gamma_sweep(names: dict[str, str], n_eval: int) -> dict:
    """The strongest scripted sensor attack's median SSE per Γ̄ (no learned attacker)."""
    seeds = eval_seeds(0, n_eval)
    out: dict = {"gammas": list(GAMMAS), "defenders": {}}
    for label, spec in names.items():
        row = []
        for g in GAMMAS:
            b = AttackBudget(f"sensor-{g:g}", sensor=g)
            worst = 0.0
            for wave in scripted_attacks(b, 20.0).values():
                m = run_attack(wave, spec, b, SCENARIO, seeds, 10, "steady", random_init=True)
                s = summarise(m)["steady_state_error"]["median"]
                worst = max(worst, float(s))
            row.append(worst)
        out["defenders"][label] = row
        print(f"sweep {label}: {[round(v, 4) for v in row]}", flush=True)
    return out


def plot_sweep(sweep: dict, path: Path) -> None:
    from training.evaluation.plots import _figure, _save

    fig, (ax,) = _figure(1, panel=(6.5, 4.0))
    for label, row in sweep["defenders"].items():
        ax.plot(sweep["gammas"], np.where(np.isfinite(row), row, np.nan), "o-", label=label)
    ax.set_xlabel("sensor bound Γ̄")
    ax.set_ylabel("worst scripted team SSE (median)")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    _save(fig, path)


def markdown_table(table: dict) -> str:
    """The docs/adversary.md tables, one per budget: per defender the median team SSE [95 %
    bootstrap CI] with no attack, under the strongest scripted attack (named) and under the
    learned attacker, each number quoted from worst_case.json by the docs' ``results``
    placeholder; divergences out of the evaluation seeds where there are any."""

    def q(path: str, spec: str = ".3f") -> str:
        return f'{{{{ results("worst_case.json", "{path}", "{spec}") }}}}'

    def cell(path: str, c: dict) -> str:
        if not isinstance(c["sse_median"], (int, float)):  # "inf": most seeds diverged
            return f"diverged ({c['diverged']})"
        lo, hi = (q(f"{path}.sse_ci95.{j}") if isinstance(c["sse_ci95"][j], (int, float))
                  else "∞" for j in (0, 1))  # fmt: skip
        text = f"{q(path + '.sse_median')} [{lo}, {hi}]"
        return text + (f", {c['diverged']} div." if c["diverged"] else "")

    out = []
    for b in BUDGET_NAMES:
        rows = [(label, cells[b]) for label, cells in table["cells"].items() if b in cells]
        if not rows:
            continue
        out += [f"**Budget `{b}`**", "",
                "| defender | no attack | strongest scripted | | learned attacker |",
                "|---|---|---|---|---|"]  # fmt: skip
        for label, c in rows:
            base = f"cells.{label}.{b}"
            out.append(f"| `{label}` | {cell(base + '.no_attack', c['no_attack'])} | "
                       f"{cell(base + '.scripted', c['scripted'])} | `{c['scripted']['name']}` | "
                       f"{cell(base + '.learned', c['learned'])} |")  # fmt: skip
        out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "examples" / "attacks"))
    p.add_argument("--only", action="append", help="defender label(s) to run (repeatable)")
    p.add_argument("--budgets", default=",".join(BUDGET_NAMES))
    p.add_argument("--eval-seeds", type=int, default=16)
    p.add_argument("--sweep", action="store_true")
    p.add_argument("--table", action="store_true", help="print the docs table and stop")
    p.add_argument(
        "--rebuild",
        action="store_true",
        help="rebuild the table from every finished OUT/<defender>-<budget> folder",
    )
    args = p.parse_args(argv)
    if args.table:
        import json

        print(markdown_table(json.loads(TABLE.read_text())))
        return 0
    names = {k: v for k, v in defenders().items() if not args.only or k in args.only}
    import json

    if args.rebuild:
        table = json.loads(TABLE.read_text()) if TABLE.exists() else {"cells": {}}
        for label in defenders():
            for budget in BUDGET_NAMES:
                done = Path(args.out) / f"{label}-{budget}" / "attack.json"
                if done.exists():
                    table["cells"].setdefault(label, {})[budget] = _cell(
                        json.loads(done.read_text())
                    )
        table["cells"] = {k: table["cells"][k] for k in defenders() if k in table["cells"]}
        write_json(TABLE, table)
        return 0

    table = json.loads(TABLE.read_text()) if TABLE.exists() else {}
    table.setdefault("cells", {})
    table.update({"scenario": SCENARIO, "random_init": True, "eval_seeds": args.eval_seeds,
                  "objective": "steady", "metric": "team SSE (docs/model.md §7), median"})  # fmt: skip
    for budget in [b for b in args.budgets.split(",") if b]:
        for label, spec in names.items():
            out = Path(args.out) / f"{label}-{budget}"
            t0 = time.perf_counter()
            res = attack(spec, budget, out, seed=0, n_eval=args.eval_seeds, progress=False,
                         **TABLE_ATTACKER)  # fmt: skip
            _slim(out)
            table["cells"].setdefault(label, {})[budget] = _cell(res)
            write_json(TABLE, table)
            c = table["cells"][label][budget]
            print(f"{label:>24} {budget:>9}: none {c['no_attack']['sse_median']:.4g}  scripted "
                  f"{c['scripted']['sse_median']:.4g} ({c['scripted']['name']})  learned "
                  f"{c['learned']['sse_median']:.4g}  [{time.perf_counter() - t0:.0f} s]",
                  flush=True)  # fmt: skip
    if args.sweep:
        sweep = gamma_sweep(names, args.eval_seeds)
        write_json(SWEEP, sweep)
        plot_sweep(sweep, ROOT / "docs" / "figures" / "adversary" / "gamma_sweep.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
