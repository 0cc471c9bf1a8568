"""The strongest learned attacker of ``mas-envs attack`` against every analytic law, in the
three budgets: paid on the steady-state error itself (``--objective peak``), reading clock
features (``--clock``), trained twice — from scratch and from the strongest scripted attack —
with the strongest checkpoint of the two kept (``--base both``, training/attacker_selection.py).

    python examples/strongest_attacker.py [--out results/strongest-attacker] [--only LAW ...]
    python examples/strongest_attacker.py --table    # the docs table

Each (law, budget) is one resumable ``mas-envs attack`` folder ``OUT/<law>-<budget>/`` on the
evaluation seeds of the worst-case table; ``benchmarks/results/strongest_attacker.json`` is
rewritten after every cell: the median team SSE (bootstrap CI, divergences) with no attack,
under the strongest scripted attack, under this attacker and under the worst-case table's
(``steady``) attacker, and which training the selected attacker came from (docs/adversary.md).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mas_envs.files import write_json  # noqa: E402
from training.attack import attack  # noqa: E402
from training.scripted_attacks import FREQUENCIES  # noqa: E402

LAWS = ("adaptive-fuzzy", "adaptive-fuzzy-nussbaum", "smc-paper", "conventional", "pd",
        "adaptive-fuzzy-predictive")  # fmt: skip
BUDGETS = ("paper", "injection", "full")
OUT = ROOT / "benchmarks" / "results" / "strongest_attacker.json"


def _pick(s: dict) -> dict:
    sse = s["steady_state_error"]
    return {"sse_median": sse["median"], "sse_ci95": sse["ci95"], "diverged": s["diverged"]}


def markdown_table(data: dict) -> str:
    """The docs/adversary.md table: per law and budget the median team SSE with no attack,
    under the strongest scripted attack, the worst-case table's attacker and this one (each
    quoted from strongest_attacker.json by the docs' ``results`` placeholder), and where the
    selected attacker came from."""

    def q(path: str, spec: str = ".3f") -> str:
        return f'{{{{ results("strongest_attacker.json", "{path}", "{spec}") }}}}'

    def sse(path: str, c: dict | None) -> str:
        if c is None:
            return "—"
        if not isinstance(c["sse_median"], (int, float)):
            return f"diverged ({c['diverged']})"
        return q(f"{path}.sse_median") + (f", {c['diverged']} div." if c["diverged"] else "")

    out = ["| law | budget | no attack | strongest scripted | table's attacker | strongest "
           "learned | selected |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for law, cells in data["cells"].items():
        for b, c in cells.items():
            base = f"cells.{law}.{b}"
            run, steps = c["selected"].split(":")
            origin = ("from the scripted attack" if c["from_scripted"] else "from scratch") + (
                ", untrained" if steps == "0" else f", {int(steps) / 1e6:.2f} M steps"
            )
            out.append(f"| `{law}` | `{b}` | {sse(base + '.no_attack', c['no_attack'])} | "
                       f"{sse(base + '.scripted', c['scripted'])} | "
                       f"{sse(base + '.learned_steady', c['learned_steady'])} | "
                       f"{sse(base + '.learned', c['learned'])} | {origin} |")  # fmt: skip
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/strongest-attacker")
    p.add_argument("--only", nargs="*", default=list(LAWS))
    p.add_argument("--table", action="store_true", help="print the docs table and stop")
    args = p.parse_args(argv)
    if args.table:
        print(markdown_table(json.loads(OUT.read_text())))
        return 0
    table = json.loads((ROOT / "benchmarks" / "results" / "worst_case.json").read_text())
    done = json.loads(OUT.read_text()) if OUT.exists() else {}
    cells = done.get("cells", {})
    for law in args.only:
        for budget in BUDGETS:
            folder = Path(args.out) / f"{law}-{budget}"
            res = attack(law, budget, folder, objective="peak", clock=FREQUENCIES, base="both",
                         progress=False, figures=False)  # fmt: skip
            for run in ("attacker-training", "attacker-training-base"):
                for sub in ("checkpoints", "tb"):
                    shutil.rmtree(folder / run / sub, ignore_errors=True)
            steady = table["cells"].get(law, {}).get(budget, {}).get("learned")
            sel = res["training"]["selection"]
            cells.setdefault(law, {})[budget] = {
                "no_attack": _pick(res["no_attack"]),
                "scripted": {"name": res["strongest_scripted"]["name"],
                             **_pick(res["strongest_scripted"])},
                "learned": _pick(res["learned"]),
                "learned_steady": steady,
                "learned_at_least_as_damaging": res["learned_at_least_as_damaging"],
                "selected": sel["selected"],
                "from_scripted": sel["selected"].startswith("attacker-training-base"),
                "candidates": sel["candidates"],
            }  # fmt: skip
            c = cells[law][budget]
            none, scr, lrn = (
                float(c[k]["sse_median"]) for k in ("no_attack", "scripted", "learned")
            )
            print(f"{law:>26} {budget:>9}: none {none:.3f}  scripted {scr:.3f} "
                  f"({c['scripted']['diverged']} div.)  learned {lrn:.3f} "
                  f"({c['learned']['diverged']} div., {c['selected']})", flush=True)  # fmt: skip
            write_json(OUT, {"objective": "peak", "clock": list(FREQUENCIES), "base": "both",
                             "metric": "team SSE, median over the worst-case table's 16 "
                             "evaluation seeds", "cells": cells})  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
