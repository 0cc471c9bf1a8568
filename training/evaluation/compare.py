"""``mas-envs compare``: every policy on every scenario, same seeds, same metrics (docs/model.md §7).

Writes ``results.json``, ``results.csv``, ``results.md`` (the paper's Table 2 form, with the
paper's own figures as a separate, labelled reference row), the paper's figures (PNG) and the
recorded runs (``runs/<scenario>__<policy>.npz``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import PolicyOutputError
from mas_envs import make_scenario
from mas_envs.config.validation import check_decision_interval, check_integer
from mas_envs.files import atomic_dir, check_out_dir, safe_name, strict_number, write_json
from training.evaluation.budget import check_episodes, check_record
from training.evaluation.methods import ALL_CONTROLLERS, Method, resolve
from training.evaluation.metrics import METRICS, check_horizon
from training.evaluation.rollout import Rollout, rollout

DEFAULT_SCENARIOS = ("paper-nominal", "paper-fault-attack")
DEFAULT_CONTROLLERS = ALL_CONTROLLERS
#: the paper's Table 2 (fault + attack), as printed — a reference, never a result
PAPER_TABLE2 = {
    "proposed (paper)": {"settling_time": 6.2, "steady_state_error": 0.078, "control_effort": 12.5},
    "Li & Wang 2020 (paper)": {
        "settling_time": 10.0,
        "steady_state_error": 0.120,
        "control_effort": 18.7,
    },
}


def summarise(values: np.ndarray) -> dict[str, Any]:
    """``{"mean", "std", "per_seed"}``; non-finite values are written as the strings
    ``"inf"`` / ``"nan"`` (strict JSON); a mean over seeds with any ``inf`` is ``"inf"``."""
    v = np.asarray(values, dtype=float).reshape(-1)
    with np.errstate(invalid="ignore"):
        mean = float(np.mean(v))
        std = float(np.std(v)) if np.all(np.isfinite(v)) else math.inf
    return {"mean": strict_number(mean), "std": strict_number(std),
            "per_seed": [strict_number(x) for x in v]}  # fmt: skip


def compare(
    scenarios: Sequence[str] = DEFAULT_SCENARIOS,
    controllers: Sequence[str] = DEFAULT_CONTROLLERS,
    seeds: int = 10,
    out_dir: str | Path = "results/compare",
    policies: Sequence[Any] = (),
    figures: bool = True,
    progress: bool = True,
    overrides: dict[str, Any] | None = None,
    log: Callable[[str], None] = print,
    decision_interval: int | None = None,
) -> dict[str, Any]:
    """Run the comparison and write its files; returns the ``results.json`` content.

    ``decision_interval`` k runs every analytic controller deciding every k control steps
    (action held in between) for a comparison at a learned policy's rate; learned policies
    always run at the rate they were trained at (a different k is an error).
    """
    k_ctl = 1 if decision_interval is None else check_decision_interval(decision_interval)

    # ---- validate everything before computing or writing anything
    out = check_out_dir(out_dir, "compare")
    check_integer("seeds", seeds, 1, "seeds 0..K-1")
    if not scenarios:
        raise ValueError("no scenario to compare on; give at least one --scenario")
    methods = resolve(controllers, policies, "compare")
    built = {s: make_scenario(s, **(overrides or {})) for s in scenarios}
    n_methods = len(controllers) + len(policies)
    check_episodes(seeds * len(built) * n_methods, f"compare with {seeds:,} seeds")
    for name, sc in built.items():  # one (scenario, method) job records every seed at once
        check_record(seeds, sc.max_steps, sc.n_agents, f"compare on {name}")
        check_horizon(sc.duration, f"scenario {name}")
    learned = _load_policies([m for m in methods if m.kind == "policy"])
    for name, pol in learned.items():
        if decision_interval is not None and pol.decision_interval != k_ctl:
            raise ValueError(
                f"policy {name} was trained deciding every {pol.decision_interval} control steps; "
                f"--decision-interval {k_ctl} would evaluate it at another rate"
            )
    rates = {c: k_ctl for c in controllers} | {p: q.decision_interval for p, q in learned.items()}
    jobs = [(s, c) for s in scenarios for c in controllers] + [
        (s, p) for s in scenarios for p in learned
    ]
    results: dict[str, Any] = {
        "seeds": list(range(seeds)),
        "decision_interval": rates,  # control steps per decision, per policy
        "scenarios": {},
    }
    # ---- compile (first run: on both cores) before the progress bar starts, so its rate and
    # ETA are real
    from mas_envs.core.jit import compile_notice

    with compile_notice(log if progress else lambda s: None):
        _warm_up(jobs, built, learned, seeds, rates)
    # ---- run, into a temporary directory that replaces `out` only when complete
    done: list[tuple[str, str]] = []
    try:
        with atomic_dir(out, "compare") as tmp:
            (tmp / "runs").mkdir()
            _run_jobs(jobs, built, learned, rates, seeds, tmp, results, progress, log, figures,
                      done)  # fmt: skip
    except KeyboardInterrupt:
        missing = [f"{p} on {s}" for s, p in jobs if (s, p) not in done]
        log(
            f"compare interrupted after {len(done)} of {len(jobs)} runs; not finished: "
            f"{', '.join(missing[:6])}{' …' if len(missing) > 6 else ''}. {out} was left unchanged."
        )
        raise
    log(f"wrote {out / 'results.json'}, results.csv, results.md, figures/ and runs/ in {out}")
    return results


def _run_jobs(jobs, built, learned, rates, seeds, out: Path, results, progress, log, figures,
              done) -> None:  # fmt: skip
    total = sum(built[s].max_steps for s, _ in jobs)
    bar = _progress_bar(total, progress)
    runs: dict[str, dict[str, Rollout]] = {}
    try:
        for scen, pol in jobs:
            sc = built[scen]
            entry = results["scenarios"].setdefault(
                scen,
                {"description": sc.description, "control_dt": sc.control_dt, "controllers": {}},
            )
            policy = learned.get(pol, pol)
            try:
                run = rollout(
                    policy, sc, seeds, progress=(lambda k, b=bar: b.update(1)) if bar else None,
                    decision_interval=rates[pol],
                )  # fmt: skip
            except PolicyOutputError:
                raise  # a broken policy fails the comparison (its output dir stays unchanged)
            except ValueError as exc:  # e.g. smc-paper on a graph-mode scenario
                entry["controllers"][pol] = {"skipped": str(exc)}
                log(f"skip {pol} on {scen}: {exc}")
                if bar:
                    bar.update(sc.max_steps)
                done.append((scen, pol))
                continue
            if bar and run.diverged.all():
                bar.update(sc.max_steps - int(run.diverged_step.max()))
            run.save(out / "runs" / f"{safe_name(scen)}__{safe_name(pol)}.npz")
            runs.setdefault(scen, {})[pol] = run
            m = run.metrics()
            entry["controllers"][pol] = {k: summarise(m[v]) for k, v in METRICS.items()}
            done.append((scen, pol))
    finally:
        if bar:
            bar.close()
    write_json(out / "results.json", results, indent=2, newline=False)
    _write_csv(out / "results.csv", results)
    (out / "results.md").write_text(markdown_table(results))
    if figures:
        from training.evaluation.plots import paper_figures

        results["figures"] = [str(p.relative_to(out)) for p in paper_figures(runs, out / "figures")]
        write_json(out / "results.json", results, indent=2, newline=False)


def _warm_up(jobs, built, learned, seeds: int, rates) -> None:
    """One decision and one step of every analytic job at its batch size: compiles (or loads
    from the cache) every kernel the runs will call, the block kernel in a second process
    (:mod:`mas_envs.core.side_compile`) while this one compiles the laws and the step's tail
    (:meth:`~mas_envs.BatchedCore.compile_step_tail`)."""
    from mas_envs import BatchedCore
    from mas_envs.core import side_compile
    from training.evaluation.episodes import start_episodes

    side, steps, ok = side_compile.start(), [], False  # the steps wait for the side process
    try:
        for scen, pol in jobs:
            if pol in learned:
                continue
            core = BatchedCore(built[scen], seeds)
            try:
                ctl, _, obs = start_episodes(pol, core, list(range(seeds)), rates[pol])
            except ValueError:  # skipped in the run too (e.g. smc-paper on a graph-mode scenario)
                continue
            a = np.asarray(ctl.act_batch(obs), dtype=np.float32).astype(float)
            steps.append((core, a.reshape(core.n_envs, core.n_agents) * core.scenario.u_max))
        if steps:  # the step's tail compiles here, while the block kernel compiles beside
            steps[0][0].compile_step_tail()
        ok = True
    finally:
        side_compile.finish(side, cancel=not ok)
    for core, u in steps:
        core.step(u)


def _load_policies(methods: Sequence[Method]) -> dict[str, Any]:
    """The policies, built now and named as they name themselves (``algo:folder`` for a run)."""
    out = {}
    for m in methods:
        pol = m.load()  # a fresh object per --policy (each is renamed below)
        name, k = pol.name, 2
        while name in out:  # two runs whose folders share a name
            name, k = f"{pol.name}#{k}", k + 1
        pol.name = name
        out[name] = pol
    return out


def _progress_bar(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="step", desc="compare", smoothing=0.05)


def _write_csv(path: Path, results: dict) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        seeds = results["seeds"]
        w.writerow(
            ["scenario", "controller", "metric", "mean", "std"] + [f"seed_{s}" for s in seeds]
        )
        for scen, entry in results["scenarios"].items():
            for ctl_name, metrics in entry["controllers"].items():
                for metric, s in metrics.items():
                    if metric == "skipped":
                        continue
                    w.writerow([scen, ctl_name, metric, s["mean"], s["std"], *s["per_seed"]])


def _fmt(s: dict, digits: int) -> str:
    mean, std = s["mean"], s["std"]
    if isinstance(mean, str):
        finite = [v for v in s["per_seed"] if not isinstance(v, str)]
        return f"{mean} ({len(finite)}/{len(s['per_seed'])} finite)"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def markdown_table(results: dict) -> str:
    """The paper's Table 2 layout: method × (settling time, steady-state error, control effort)."""
    n = len(results["seeds"])
    lines = [
        "# Comparison (measured)",
        "",
        f"Mean ± std over {n} seeds (seeds {results['seeds'][0]}…{results['seeds'][-1]}). Team "
        "figures (docs/model.md §7): settling time ST = max_i ST_i (δ = 0.1, `inf` = never settles), "
        "steady-state error SSE = max_i max_{t∈[10,20]} |e_i|, control effort "
        "CE = mean_i sqrt(∫u_i² dt) of the commanded input.",
        "",
    ]
    rates = results.get("decision_interval", {})
    for scen, entry in results["scenarios"].items():
        dt = entry.get("control_dt", 0.01)
        lines += [f"## {scen}", "", entry.get("description", ""), ""]
        lines += [
            "| Method | decides every | Settling time (s) | Steady-state error | Control effort | diverged |",
            "|---|---|---|---|---|---|",
        ]
        for name, m in entry["controllers"].items():
            k = rates.get(name, 1)
            every = f"{k * dt:g} s ({k} step{'s' if k > 1 else ''})"
            if "skipped" in m:
                lines.append(f"| {name} | {every} | skipped: {m['skipped']} | | | |")
                continue
            div = sum(1 for v in m["diverged"]["per_seed"] if v)
            lines.append(
                f"| {name} | {every} | {_fmt(m['settling_time'], 2)} | "
                f"{_fmt(m['steady_state_error'], 3)} | {_fmt(m['control_effort'], 1)} | {div}/{n} |"
            )
        if scen == "paper-fault-attack":
            lines += [
                "| *reference, not measured:* | | | | | |",
                *(
                    f"| *{k}* | | *{v['settling_time']}* | *{v['steady_state_error']}* | *{v['control_effort']}* | |"
                    for k, v in PAPER_TABLE2.items()
                ),
            ]
        lines.append("")
    lines += [
        "The italic rows are the paper's own Table 2 (fault + attack) under its unstated definitions; "
        "they are printed for reference and were not produced by this code. `conventional` is a "
        'labelled stand-in for the paper\'s unspecified "Li & Wang (2020)" method.',
        "",
    ]
    return "\n".join(lines)
