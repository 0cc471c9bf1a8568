"""How the attacker explores decides what it finds: PPO attackers against
``adaptive-fuzzy-nussbaum`` (budget ``paper``, paid the tracking cost of the whole episode,
``objective="tracking"``, 2 M agent-steps, one
training seed each) with i.i.d. Gaussian noise per decision at σ = 0.37 and σ = 1, and with
gSDE (noise correlated in time, resampled every 16 decisions or once per rollout), beside the
scripted grid's strongest attacks.

    python examples/attacker_exploration.py   # writes benchmarks/results/attacker_exploration.json
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import replace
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

DEFENDER, BUDGET, SCENARIO = "adaptive-fuzzy-nussbaum", "paper", "paper-fault-attack"
VARIANTS = {
    "iid_sigma_0.37": {"use_sde": False, "log_std_init": -1.0},
    "iid_sigma_1": {"use_sde": False, "log_std_init": 0.0},
    "gsde_per_rollout": {"use_sde": True, "sde_sample_freq": -1, "log_std_init": -1.0},
    "gsde_16": {"use_sde": True, "sde_sample_freq": 16, "log_std_init": -1.0},
}


def measure(attack, seeds) -> dict:
    m = run_attack(attack, DEFENDER, BUDGET, SCENARIO, seeds, 10, "tracking", random_init=True)
    sse = np.where(m["diverged"], np.inf, m["steady_state_error"])
    return {"sse_median": float(np.median(sse)), "return": float(m["team_return"].mean())}


def main() -> int:
    seeds = eval_seeds(0, 16)
    grid = scripted_attacks(make_budget(BUDGET), 20.0)
    scripted = {name: measure(w, seeds) for name, w in grid.items()}
    out: dict = {"defender": DEFENDER, "budget": BUDGET, "eval_seeds": seeds,
                 "no_attack": measure(None, seeds), "learned": {}}  # fmt: skip
    for key, pick in (("sse_median", max), ("return", min)):
        name = pick(scripted, key=lambda n: scripted[n][key])
        out[f"strongest_scripted_by_{key}"] = {"name": name, **scripted[name]}
    base = attacker_config(DEFENDER, BUDGET, SCENARIO, 0, objective="tracking")
    with tempfile.TemporaryDirectory() as tmp:
        for name, changes in VARIANTS.items():
            train(replace(base, **changes), Path(tmp) / name, progress_bar=False)
            out["learned"][name] = {**changes, **measure(load_policy(Path(tmp) / name), seeds)}
            print(name, out["learned"][name], flush=True)
    write_json(ROOT / "benchmarks" / "results" / "attacker_exploration.json", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
