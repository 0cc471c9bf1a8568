"""Which game should the attacker be paid on? Two attackers against ``adaptive-fuzzy``
(budget ``paper``, paper-fault-attack with random initial states), one paid the negative of the
defenders' whole reward (``objective="reward"``: tracking, effort and command-rate terms), one
the negative of its tracking part (``"tracking"``), each measured on the team SSE and on both
games' returns beside the scripted attacks that are strongest on each.

    python examples/attacker_objective.py        # writes benchmarks/results/attacker_objective.json
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mas_envs.adversary import make_budget  # noqa: E402
from mas_envs.files import write_json  # noqa: E402
from training.attack import attacker_config, eval_seeds  # noqa: E402
from training.attacker import run_attack  # noqa: E402
from training.policy import load_policy  # noqa: E402
from training.scripted_attacks import scripted_attacks  # noqa: E402
from training.train import train  # noqa: E402

DEFENDER, BUDGET, SCENARIO = "adaptive-fuzzy", "paper", "paper-fault-attack"


def measure(attack, seeds) -> dict:
    out = {}
    for game in ("reward", "tracking"):
        m = run_attack(attack, DEFENDER, BUDGET, SCENARIO, seeds, 10, game, random_init=True)
        out[f"return_{game}"] = float(m["team_return"].mean())
        out["sse_median"] = float(np.median(np.where(m["diverged"], np.inf, m["steady_state_error"])))
    return out


def main() -> int:
    seeds = eval_seeds(0, 16)
    grid = scripted_attacks(make_budget(BUDGET), 20.0)
    scripted = {name: measure(w, seeds) for name, w in grid.items()}
    result: dict = {"defender": DEFENDER, "budget": BUDGET, "eval_seeds": seeds,
                    "no_attack": measure(None, seeds)}  # fmt: skip
    for key in ("sse_median", "return_reward", "return_tracking"):
        pick = (max if key == "sse_median" else min)(scripted, key=lambda n: scripted[n][key])
        result[f"strongest_scripted_by_{key}"] = {"name": pick, **scripted[pick]}
    with tempfile.TemporaryDirectory() as tmp:
        for objective in ("reward", "tracking"):
            cfg = attacker_config(DEFENDER, BUDGET, SCENARIO, 0, None, objective)
            train(cfg, Path(tmp) / objective, progress_bar=False)
            result[f"learned_{objective}"] = measure(load_policy(Path(tmp) / objective), seeds)
    write_json(ROOT / "benchmarks" / "results" / "attacker_objective.json", result)
    print(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
