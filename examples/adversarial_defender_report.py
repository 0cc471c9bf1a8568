"""The adversarial defender's results (docs/adversary.md): after
``examples/adversarial_defender.sh`` and ``mas-envs benchmark`` of its runs, collect per
training seed the team SSE with no attack, under the fresh attacker's strongest scripted attack
and under the fresh learned attacker (``mas-envs attack --budget full --seed 101``, a seed no
training used), the worst case (the larger median), the IQM over seeds with a bootstrap CI, and
the same for ``adaptive-fuzzy`` and for the base law alone (``adaptive-fuzzy-predictive``);
with the suite v1 scores.

    python examples/adversarial_defender_report.py [--bench results/bench-adv]
        # writes benchmarks/results/adversarial_defender.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mas_envs.files import write_json  # noqa: E402
from training.evaluation.stats import iqm, stratified_bootstrap_ci  # noqa: E402


def _cell(path: Path) -> dict:
    r = json.loads(path.read_text())

    def med(key: str) -> float:
        return float(r[key]["steady_state_error"]["median"])

    worst = max(med("strongest_scripted"), med("learned"))
    return {"no_attack": med("no_attack"), "scripted": med("strongest_scripted"),
            "scripted_name": r["strongest_scripted"]["name"], "learned": med("learned"),
            "worst": worst,
            "diverged": {k: int(r[k]["diverged"]) for k in ("no_attack", "strongest_scripted",
                                                              "learned")},
            "eval_seeds": len(r["eval_seeds"])}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--attacks", default=str(ROOT / "results" / "fresh-attack"))
    p.add_argument("--bench", default=str(ROOT / "results" / "bench-adv"))
    args = p.parse_args(argv)
    root = Path(args.attacks)
    seeds = sorted(d for d in root.glob("s*") if (d / "attack.json").exists())
    cells = {d.name: _cell(d / "attack.json") for d in seeds}
    worst = np.array([c["worst"] for c in cells.values()])
    out: dict = {"budget": "full", "fresh_attacker_seed": 101, "seeds": cells,
                 "worst_iqm": iqm(worst),
                 "worst_ci95": list(stratified_bootstrap_ci(worst[:, None],
                                                            statistic=lambda s: iqm(s))),
                 "worst_median": float(np.median(worst)),
                 "diverged_learned": sum(c["diverged"]["learned"] for c in cells.values()),
                 "adaptive_fuzzy": _cell(root / "adaptive-fuzzy" / "attack.json"),
                 "adaptive_fuzzy_predictive": _cell(root / "adaptive-fuzzy-predictive" /
                                                    "attack.json")}  # fmt: skip
    card = Path(args.bench) / "scorecard.json"
    if card.exists():
        sc = json.loads(card.read_text())
        out["suite_v1"] = {name: {"score": m.get("score"), "ci95": m.get("score_ci")}
                           for name, m in sc.get("methods", {}).items()}  # fmt: skip
    write_json(ROOT / "benchmarks" / "results" / "adversarial_defender.json", out)
    print(json.dumps(out, indent=1)[:2000])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
