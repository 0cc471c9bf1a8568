"""Adversarial training of the followers (``mas-envs train --adversary BUDGET``): RARL's
alternation of two learners, each an ordinary resumable :func:`training.train.train` run.

Round ``r`` of ``cfg.adversary_rounds``:

1. the attacker (``DIR/attacker``, a run of ``mas-envs attack``'s configuration,
   :func:`training.attack.attacker_config`) trains ``cfg.adversary_timesteps``
   more agent-steps against the current defender: the base law ``cfg.residual`` (the
   defender's starting point) in round 0, the defender run ``DIR`` after;
2. the defender (``DIR``, the followers' run) trains ``cfg.timesteps / rounds`` more against
   that attacker, frozen, on :class:`~mas_envs.integrations.adversary_vec_env.DefenderVecEnv`
   (the attacker acts in the first ``cfg.attacked_share`` of the envs).

After each round ``DIR/adversary.jsonl`` gets the defender's median team SSE on
``cfg.eval_scenario`` (random initial states, seeds 2000…) with no attack and under the
round's attacker. ``DIR`` is an ordinary run directory: ``compare``, ``benchmark`` and
``mas-envs attack --defender DIR`` load it. Interrupted, it continues with ``mas-envs train
--resume DIR`` from the phase it was in (``DIR/adversary-config.yaml`` holds the whole
training's configuration, ``DIR/adversary.json`` the round and phase reached).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from mas_envs.files import atomic_write, check_out_dir, check_path, write_manifest
from training.config import TrainConfig

#: the attacker's seed offset from the defender's (its envs never share the defender's seeds)
ATTACKER_SEED = 7919
#: the whole training's configuration (``config.yaml`` holds the current phase's)
CONFIG = "adversary-config.yaml"
#: evaluation seeds of the per-round record
EVAL_SEEDS = tuple(range(2000, 2008))


def _progress(out: Path) -> dict:
    path = out / "adversary.json"
    return json.loads(path.read_text()) if path.exists() else {"rounds_done": 0, "phase": 0}


def _save_progress(out: Path, state: dict) -> None:
    atomic_write(out / "adversary.json", lambda p: p.write_text(json.dumps(state) + "\n"))


def _record(cfg: TrainConfig, out: Path, round_: int) -> dict:
    from training.attacker import run_attack
    from training.policy import load_policy

    attacker = load_policy(out / "attacker")
    line: dict = {"round": round_}
    for name, attack in (("no_attack", None), ("attacked", attacker)):
        m = run_attack(attack, str(out), cfg.adversary, cfg.eval_scenario, list(EVAL_SEEDS),
                       attacker.decision_interval, "steady", random_init=True)  # fmt: skip
        sse = np.where(m["diverged"], np.inf, m["steady_state_error"])
        line[name] = {"sse_median": float(np.median(sse)), "diverged": int(m["diverged"].sum())}
    with (out / "adversary.jsonl").open("a") as f:
        f.write(json.dumps(line) + "\n")
    return line


def train_adversarial(cfg: TrainConfig, out: str | Path, resume: bool = False,
                      progress_bar: bool = True):  # fmt: skip
    """Train the followers per ``cfg`` (``cfg.adversary`` set) against learning attackers into
    ``out`` (module docstring); returns the defender's last :class:`~training.train.TrainResult`."""
    from training.attack import attacker_config
    from training.policy import load_policy
    from training.train import train

    if resume:
        out = check_path(out, "--resume")
        if not (out / "adversary.json").exists():
            raise FileNotFoundError(f"cannot resume {out}: it holds no adversarial training "
                                    "(adversary.json)")  # fmt: skip
    else:
        out = check_out_dir(out, "train", replace=False)
        if (out / "model.zip").exists() or (out / "adversary.json").exists():
            raise FileExistsError(
                f"{out} already holds a trained run; use --resume {out} or another --out"
            )
        out.mkdir(parents=True, exist_ok=True)
        write_manifest(out, "train")
        atomic_write(out / CONFIG, cfg.to_yaml)
        _save_progress(out, {"rounds_done": 0, "phase": 0})
    state = _progress(out)
    per_round = max(1, cfg.timesteps // cfg.adversary_rounds)
    res = None
    for r in range(state["rounds_done"], cfg.adversary_rounds):
        if state["phase"] == 0:  # the attacker learns against the current defender
            defender = str(out) if (out / "model.zip").exists() else (cfg.residual or "zero")
            att = attacker_config(defender, cfg.adversary, cfg.scenario, cfg.seed + ATTACKER_SEED,
                                  (r + 1) * cfg.adversary_timesteps)  # fmt: skip
            run = out / "attacker"
            a = train(att, run, resume=(run / "meta.json").exists(), progress_bar=progress_bar)
            if a.stopped_by:
                return a
            state = {"rounds_done": r, "phase": 1}
            _save_progress(out, state)
        d_cfg = replace(cfg, timesteps=(r + 1) * per_round)
        res = train(d_cfg, out, resume=(out / "meta.json").exists(), progress_bar=progress_bar,
                    opponent=load_policy(out / "attacker"))  # fmt: skip
        if res.stopped_by:
            return res
        line = _record(cfg, out, r)
        print(f"round {r + 1}/{cfg.adversary_rounds}: median team SSE "
              f"{line['no_attack']['sse_median']:.4g} with no attack, "
              f"{line['attacked']['sse_median']:.4g} under the round's attacker")  # fmt: skip
        state = {"rounds_done": r + 1, "phase": 0}
        _save_progress(out, state)
    if res is None:  # every round was done already
        from training.train import TrainResult

        done = json.loads((out / "meta.json").read_text())["num_timesteps"]
        print(f"{out}: all {cfg.adversary_rounds} rounds are done; nothing to do")
        return TrainResult(out, int(done), 0.0)
    return res
