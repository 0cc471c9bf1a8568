"""Attackers paid on the steady-state error itself (``--objective peak``) against the laws and
runs where the ``steady`` attacker fell short of the strongest scripted attack.

    python examples/attacker_peak.py [--out results/attacker-peak] [--budget paper] [DEFENDER ...]

Each defender gets ``mas-envs attack --budget B --objective peak`` with the attack defaults
(resumable: a finished folder is read back), on the evaluation seeds of the worst-case table;
``benchmarks/results/attacker_peak.json`` records, per defender, the median team SSE with no
attack, under the strongest scripted attack and under the peak attacker, beside the ``steady``
attacker's of ``benchmarks/results/worst_case.json`` (docs/adversary.md, Findings).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mas_envs.files import write_json  # noqa: E402
from training.attack import attack  # noqa: E402

DEFENDERS = ("adaptive-fuzzy-nussbaum", "adaptive-fuzzy", "examples/runs/direction-aware")
OUT = ROOT / "benchmarks" / "results" / "attacker_peak.json"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("defenders", nargs="*", default=list(DEFENDERS))
    p.add_argument("--out", default="results/attacker-peak")
    p.add_argument("--budget", default="paper")
    args = p.parse_args(argv)
    table = json.loads((ROOT / "benchmarks" / "results" / "worst_case.json").read_text())
    rows = {}
    for d in args.defenders:
        name = Path(d).name
        res = attack(d, args.budget, Path(args.out) / f"{name}-{args.budget}", objective="peak",
                     clock=None, base=None, progress=False, figures=False)  # fmt: skip
        med = lambda s: s["steady_state_error"]["median"]  # noqa: E731
        steady = table["cells"].get(name, {}).get(args.budget, {}).get("learned", {})
        rows[name] = {"no_attack": med(res["no_attack"]),
                      "scripted": med(res["strongest_scripted"]),
                      "scripted_name": res["strongest_scripted"]["name"],
                      "learned_peak": med(res["learned"]),
                      "learned_steady": steady.get("sse_median"),
                      "peak_at_least_as_damaging": res["learned_at_least_as_damaging"],
                      "attacker_timesteps": res["training"]["timesteps"]}  # fmt: skip
        r = rows[name]
        print(f"{name:>24}: none {r['no_attack']:.3f}  scripted {r['scripted']:.3f}  "
              f"steady attacker {r['learned_steady']}  peak attacker {r['learned_peak']:.3f}",
              flush=True)  # fmt: skip
    write_json(OUT, {"budget": args.budget, "objective": "peak", "metric": "team SSE, median "
                     "over the worst-case table's 16 evaluation seeds", "defenders": rows})  # fmt: skip
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
