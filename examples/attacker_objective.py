"""Which game should the attacker be paid on? Three attackers against ``adaptive-fuzzy``
(budget ``full``, paper-fault-attack with random initial states), paid the negative of the
defenders' whole reward (``objective="reward"``: tracking, effort and command-rate terms), of
its tracking part (``"tracking"``), or of its tracking part from t = 10 s on (``"steady"``),
each measured on the team SSE and on every game's return, beside the scripted attacks that are
strongest on each.

    python examples/attacker_objective.py        # writes benchmarks/results/attacker_objective.json
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mas_envs.adversary import OBJECTIVES, make_budget  # noqa: E402
from mas_envs.files import write_json  # noqa: E402
from training.attack import attacker_config, eval_seeds  # noqa: E402
from training.attacker import run_attack  # noqa: E402
from training.policy import load_policy  # noqa: E402
from training.scripted_attacks import scripted_attacks  # noqa: E402
from training.train import train  # noqa: E402

DEFENDER, BUDGET, SCENARIO = "adaptive-fuzzy", "full", "paper-fault-attack"


def measure(attack, seeds) -> dict:
    out = {}
    for game in OBJECTIVES:
        m = run_attack(attack, DEFENDER, BUDGET, SCENARIO, seeds, 10, game, random_init=True)
        out[f"return_{game}"] = float(m["team_return"].mean())
        out["sse_median"] = float(
            np.median(np.where(m["diverged"], np.inf, m["steady_state_error"]))
        )
    return out


def main() -> int:
    seeds = eval_seeds(0, 16)
    grid = scripted_attacks(make_budget(BUDGET), 20.0)
    scripted = {name: measure(w, seeds) for name, w in grid.items()}
    result: dict = {"defender": DEFENDER, "budget": BUDGET, "eval_seeds": seeds,
                    "no_attack": measure(None, seeds)}  # fmt: skip
    for key in ("sse_median", *(f"return_{g}" for g in OBJECTIVES)):
        pick = (max if key == "sse_median" else min)(scripted, key=lambda n: scripted[n][key])
        result[f"strongest_scripted_by_{key}"] = {"name": pick, **scripted[pick]}
    with tempfile.TemporaryDirectory() as tmp:
        for objective in OBJECTIVES:
            cfg = attacker_config(DEFENDER, BUDGET, SCENARIO, 0, None, objective)
            train(cfg, Path(tmp) / objective, progress_bar=False)
            result[f"learned_{objective}"] = measure(load_policy(Path(tmp) / objective), seeds)
    write_json(ROOT / "benchmarks" / "results" / "attacker_objective.json", result)
    print(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
