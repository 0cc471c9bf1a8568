"""``mas-envs attack``: a defender's worst case inside a budget, learned and scripted.

:func:`attack` writes into ``out``:

* ``attacker/`` — a PPO attacker trained on the batched adversary game
  (:class:`~mas_envs.integrations.adversary_vec_env.AdversaryVecEnv`) against ``defender``: a
  run directory (:mod:`training.run_dir`) that :func:`training.load_policy` loads without
  running code, as an :class:`~training.attacker.AttackerPolicy`;
* ``scripted.json`` — every scripted attack of the budget (:mod:`training.scripted_attacks`)
  on the evaluation seeds;
* ``attack.json`` — the defenders' metrics with no attack, under the strongest scripted
  attack and under the learned attacker, per seed and summarised (median, IQR, a 95 % bootstrap
  CI of the median SSE, divergences);
* ``attack.png`` — the median team SSE of the strongest attacks, and the per-seed SSE with no
  attack, under the strongest scripted attack and under the learned attacker.

By default the attacker plays the ``peak`` game (:mod:`mas_envs.adversary.core`): each
decision pays the rise of the team's running peak |e_i| from t = 10 s on, so its return is the
steady-state error that the §7 metrics rank attacks on. Its policy also reads sin and cos of
2π f t at the scripted grid's frequencies (:func:`training.attacker.with_clock`), and it is
trained twice — from scratch and as a correction of the strongest scripted attack
(``base="both"``) — the strongest checkpoint of both trainings, the untrained ones included,
kept on selection seeds (:mod:`training.attacker_selection`): PPO's updates do not always make
it stronger (docs/adversary.md). ``objective="steady"`` (the tracking cost from t = 10 s on),
``clock=None`` and ``base=None`` give the attacker of the worst-case table and of suite v2's
pool: paid on their whole reward an attacker learns to make the defenders' command move (the
rate term), and paid on the tracking cost of the whole episode it spends its jam in the
transient (benchmarks/results/attacker_objective.json).
It trains on ``scenario`` with random initial states, its envs seeded from ``seed``;
every evaluation runs on the seeds ``10000 + seed·1000 + j``, ``j < eval_seeds``, which training
never uses. The strongest attack is the one with the largest median team SSE (a divergence
counts as infinite). The command is resumable: run again with the same arguments, it
continues an interrupted training and skips what is done; other arguments on the same
``out`` are refused.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.adversary import AdversaryCore, make_budget
from mas_envs.files import check_out_dir, read_manifest, write_json, write_manifest
from mas_envs.presets import make_scenario
from training.attacker import run_attack
from training.config import TrainConfig
from training.scripted_attacks import FREQUENCIES, scripted_attacks

#: the attacker's training defaults (PPO on the adversary VecEnv, about 1.5 min on one core
#: against an analytic law). Exploration is correlated in time (gSDE, its noise resampled every
#: 16 decisions, 1.6 s): i.i.d. noise per decision did not find the sustained attacks the scripted
#: grid finds (benchmarks/results/attacker_exploration.json)
ATTACKER_DEFAULTS = dict(algo="ppo", timesteps=2_000_000, n_envs=16, n_steps=128,
                         batch_size=2048, log_std_init=-1.0, use_sde=True, sde_sample_freq=16,
                         normalize_reward=True,
                         eval_freq=250_000, eval_seeds=4, checkpoint_freq=250_000,
                         random_init=True)  # fmt: skip
#: the metrics summarised in attack.json (docs/model.md §7, team values)
SUMMARY = ("steady_state_error", "settling_time", "control_effort", "iae")


def attacker_config(defender: str, budget: str, scenario: str = "paper-fault-attack",
                    seed: int = 0, timesteps: int | None = None,
                    objective: str = "steady", clock: tuple[float, ...] | None = None,
                    base: str | None = None) -> TrainConfig:  # fmt: skip
    """The :class:`TrainConfig` of an attacker run (:data:`ATTACKER_DEFAULTS`; ``clock`` its
    ``attacker_clock``, ``base`` its ``attacker_base``)."""
    cfg = TrainConfig(scenario=scenario, eval_scenario=scenario, seed=seed, defender=defender,
                      budget=budget, attack_objective=objective,
                      attacker_clock=tuple(clock) if clock else None, attacker_base=base,
                      **ATTACKER_DEFAULTS)  # fmt: skip
    return cfg if timesteps is None else replace(cfg, timesteps=int(timesteps))


def eval_seeds(seed: int, n: int) -> list[int]:
    """The evaluation seeds of an attack (disjoint from every training seed)."""
    return [10_000 + 1000 * int(seed) + j for j in range(n)]


def summarise(m: dict[str, np.ndarray], rng_seed: int = 0) -> dict[str, Any]:
    """Per-seed metrics -> median, IQR (divergence: inf), the 95 % bootstrap CI of the median
    team SSE, the divergence count and the mean jam share."""
    out: dict[str, Any] = {"per_seed": {k: [float(x) for x in m[k]] for k in SUMMARY}}
    for k in SUMMARY:
        v = np.where(m["diverged"], np.inf, m[k])
        q25, q75 = np.quantile(v, [0.25, 0.75], method="inverted_cdf")  # no inf − inf
        out[k] = {"median": float(np.median(v)), "q25": float(q25), "q75": float(q75)}
    sse = np.where(m["diverged"], np.inf, m["steady_state_error"])
    rng = np.random.default_rng(rng_seed)
    boot = np.median(rng.choice(sse, (2000, len(sse))), axis=1)
    lo, hi = np.quantile(boot, [0.025, 0.975], method="inverted_cdf")
    out["steady_state_error"]["ci95"] = [float(lo), float(hi)]
    out["diverged"] = int(np.count_nonzero(m["diverged"]))
    out["team_return"] = {"mean": float(np.mean(m["team_return"])),
                          "per_seed": [float(x) for x in m["team_return"]]}  # fmt: skip
    out["jam_share"] = float(np.mean(m["jam_share"]))
    return out


def _damage(summary: dict[str, Any]) -> float:
    """The median team SSE (``"inf"`` in JSON for a majority of divergences)."""
    return float(summary["steady_state_error"]["median"])


def _check_same(out: Path, args: dict[str, Any]) -> None:
    path = out / "attack-args.json"
    if path.exists():
        old = json.loads(path.read_text())
        if old != args:
            diff = {k: (old.get(k), v) for k, v in args.items() if old.get(k) != v}
            raise ValueError(f"--out {out} holds an attack with other arguments "
                             f"{ {k: a for k, (a, _) in diff.items()} }; give another --out")  # fmt: skip
    else:
        write_json(path, args)


def _train_attacker(cfg: TrainConfig, run: Path, progress: bool) -> dict[str, Any]:
    from training.run_dir import RunError, resume_point
    from training.train import train

    meta = run / "meta.json"
    if meta.exists():
        done = json.loads(meta.read_text())
        if done.get("complete") and done.get("num_timesteps", 0) >= cfg.timesteps:
            return {"timesteps": done["num_timesteps"], "resumed": False, "trained": False}
    try:
        resume_point(run)
        resume = True
    except (RunError, FileNotFoundError):
        resume = False
    res = train(cfg, run, resume=resume, progress_bar=progress)
    if res.stopped_by is not None:
        raise KeyboardInterrupt(f"training stopped by {res.stopped_by}; run the same command "
                                "again to continue")  # fmt: skip
    return {"timesteps": res.timesteps, "wall_s": res.wall_s, "resumed": resume, "trained": True}


def attack(defender: str, budget: str, out: str | Path, seed: int = 0,
           timesteps: int | None = None, scenario: str = "paper-fault-attack",
           n_eval: int = 16, objective: str = "peak", progress: bool = True,
           figures: bool = True, clock: tuple[float, ...] | None = FREQUENCIES,
           base: str | None = "both", keep_best: bool = False) -> dict[str, Any]:  # fmt: skip
    """Train an attacker against ``defender`` within ``budget`` and measure it beside the
    scripted grid (module docstring); returns what ``attack.json`` holds. The defaults are
    the strongest recipe (``objective="peak"``, clock features, ``base="both"``); the
    worst-case table's attacker is ``objective="steady", clock=None, base=None``."""
    b = make_budget(budget)
    if base == "both":
        keep_best = True  # the stronger of the two trainings is itself a selection
    named = None if base in (None, "strongest", "both") else base
    cfg = attacker_config(defender, b.name, scenario, seed, timesteps, objective, clock, named)
    k, over = cfg.decision_interval, {"random_init": True, "objective": objective}
    AdversaryCore(scenario, defender, b, 1, k, **over)  # can it run?
    out = check_out_dir(out, "attack", replace=False)
    out.mkdir(parents=True, exist_ok=True)
    if read_manifest(out) is None:
        write_manifest(out, "attack")
    _check_same(out, {"defender": defender, "budget": b.name, "seed": seed,
                      "timesteps": cfg.timesteps, "scenario": scenario, "eval_seeds": n_eval,
                      "objective": objective,
                      **({"clock": list(cfg.attacker_clock)} if cfg.attacker_clock else {}),
                      **({"base": base} if base else {}),
                      **({"keep_best": True} if keep_best else {})})  # fmt: skip
    seeds = eval_seeds(seed, n_eval)
    scripted_file = out / "scripted.json"
    if scripted_file.exists():
        scripted = json.loads(scripted_file.read_text())
    else:
        duration = make_scenario(scenario).duration
        grid = scripted_attacks(b, duration)
        scripted = {"none": summarise(run_attack(None, defender, b, scenario, seeds, k, **over))}
        for i, (name, wave) in enumerate(grid.items()):
            if progress:
                print(f"\rscripted attack {i + 1}/{len(grid)}: {name:<40}", end="", flush=True)
            scripted[name] = summarise(run_attack(wave, defender, b, scenario, seeds, k, **over))
        if progress:
            print()
        write_json(scripted_file, scripted)
    strongest = max((n for n in scripted if n != "none"), key=lambda n: _damage(scripted[n]))
    if base == "strongest":
        cfg = replace(cfg, attacker_base=strongest)
    if keep_best:
        from training.attacker_selection import select_attacker

        runs = {out / "attacker-training": cfg}
        if base == "both":
            runs[out / "attacker-training-base"] = replace(cfg, attacker_base=strongest)
        training = {run.name: _train_attacker(c, run, progress) for run, c in runs.items()}
        training["timesteps"] = max(t["timesteps"] for t in training.values())
        training["selection"] = select_attacker(list(runs), out / "attacker", defender, b,
                                                scenario, k, **over)  # fmt: skip
    else:
        training = _train_attacker(cfg, out / "attacker", progress)
    from training.policy import load_policy

    learned_pol = load_policy(out / "attacker")
    learned = summarise(run_attack(learned_pol, defender, b, scenario, seeds, k, **over))
    result = {
        "format": "mas-envs-attack/1", "defender": defender, "budget": b.to_dict(),
        "scenario": scenario, "objective": objective, "seed": seed, "eval_seeds": seeds,
        "training": training,
        "no_attack": scripted["none"], "strongest_scripted": {"name": strongest, **scripted[strongest]},
        "learned": learned,
        "learned_at_least_as_damaging": _damage(learned) >= _damage(scripted[strongest]),
        "scripted_ranking": sorted((n for n in scripted if n != "none"),
                                   key=lambda n: -_damage(scripted[n]))[:10],
    }  # fmt: skip
    write_json(out / "attack.json", result)
    if figures:
        from training.attack_plots import plot_attack

        plot_attack(result, scripted, out / "attack.png")
    return result


def attack_tools():
    """The :class:`~training.evaluation.adversarial_track.AttackTools` of this project: attacker
    runs load with :func:`training.load_policy`, an exploit trains with :func:`attack`."""
    from training.evaluation.adversarial_track import AttackTools
    from training.policy import load_policy

    return AttackTools(load_attacker=load_policy, train_attacker=attack)
