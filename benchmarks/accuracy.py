"""Integration error against scipy's ``solve_ivp`` versus the integrator and its step h, per preset.

For each preset and each setting ``INTEGRATOR:H`` (``integrator``, ``sim_dt``) the batched core
runs one episode (20 s) twice: closed loop under ``adaptive-fuzzy`` and open loop under random
actions (seeded, held over each control step). The reference runs the same episode with every
control step integrated by ``solve_ivp(DOP853, rtol=1e-10, atol=1e-12)`` on a right-hand side
evaluated in numpy from the scenario's compiled term tables (``ScipyCore``), so the only
difference is the integration. Reported: the largest |x_h - x_ref| over followers, states and
time (until the first divergence, if any) — the trajectory view of docs/accuracy.md.

With ``--metrics`` it runs the study the default integration rests on (docs/accuracy.md): every
docs/model.md §7 team metric of every analytic controller (and of the learned policies given
with ``--policy``) on every preset, ``--seeds`` random initial states, under each setting
against RK4 at ``h = 1 ms``. The change of a metric is ``|m - m_ref| / max(|m_ref|, floor)``
with ``floor = METRIC_FLOOR`` (in the metric's own unit: a metric near 0 is held to an
absolute change of ``RULE · floor``); an infinite metric (never settled, diverged) must stay
infinite. The default this supports: the setting with the fewest right-hand-side evaluations
per control step that keeps every change ``<= RULE`` and one control step within
``ONE_STEP_TOLERANCE`` of ``solve_ivp``.

Usage: ``python benchmarks/accuracy.py [--steps rk4:0.001,rk6:0.01] [--json PATH]``;
``python benchmarks/accuracy.py --metrics [--seeds 5] [--policy RUN_DIR] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import controllers
import mas_envs
from mas_envs.batched import BatchedCore
from mas_envs.files import write_json

TIGHT = dict(method="DOP853", rtol=1e-10, atol=1e-12)
TOLERANCE = 1e-6
#: the metric rule (docs/accuracy.md): every §7 metric within RULE relative of h = 1 ms ...
RULE = 1e-4
#: ... relative to max(|m|, METRIC_FLOOR): below the floor the change is held absolute
METRIC_FLOOR = 1e-3
#: team metrics compared (training.evaluation.compare.METRICS, without the 0/1 ``diverged``,
#: which is compared exactly)
STUDY_METRICS = (
    "team_settling_time", "team_steady_state_error", "team_control_effort",
    "team_control_effort_applied", "team_iae", "team_itae", "team_rmse", "team_max_u",
    "disagreement",
)  # fmt: skip


def _inside(rows, col_on, col_off, t):
    return (rows[..., col_on] <= t) & (t < rows[..., col_off])


def rhs_numpy(core: BatchedCore, e: int, x: np.ndarray, u: np.ndarray, t: float):
    """ẋ (N, m) of env ``e`` and (ρ, ζ, d, Ω) per follower, from docs/model.md §1-4 with the
    core's compiled rows; windows tested at ``t`` itself."""
    n, m = x.shape
    f = np.zeros((n, m))
    codes, prm, dist = core.codes, core.params, core.dist
    for i in range(n):
        for k in range(m):
            for q in range(codes.shape[2]):
                c, coef, fr, j = codes[i, k, q], *prm[i, k, q]
                xj = x[i, int(j)]
                f[i, k] += {
                    0: 0.0, 1: coef * xj * np.sin(fr * xj), 2: coef * xj * np.cos(fr * xj),
                    3: coef * xj, 4: coef * np.sin(fr * xj), 5: coef * xj**3,
                    6: coef * np.tanh(fr * xj),
                }[int(c)]  # fmt: skip
            for q in range(dist.shape[2]):
                a, w, ph = dist[i, k, q]
                f[i, k] += a * np.sin(w * t + ph)
    g, b, cg, ij = core.gain[e], core.bias[e], core.chgain[e], core.inj[e]  # (N, K, W)
    x1 = x[:, :1]
    v = (
        g[..., 0]
        + g[..., 5] * (t - g[..., 7])
        + g[..., 1] * np.sin(g[..., 2] * x1 + g[..., 3] * t + g[..., 4])
    )
    rho = np.prod(np.where(_inside(g, 7, 8, t), np.maximum(g[..., 6], v), 1.0), axis=1)
    z = b[..., 0] + b[..., 1] * np.cos(b[..., 2] * t + b[..., 3])
    zeta = np.sum(np.where(_inside(b, 4, 5, t), z, 0.0), axis=1)
    d = np.prod(np.where(_inside(cg, 2, 3, t), cg[..., 1], cg[..., 0]), axis=1)
    om = np.sum(
        np.where(_inside(ij, 4, 5, t), ij[..., 0] * np.sin(ij[..., 1] * t + ij[..., 2] * x1
                                                             + ij[..., 3]), 0.0), axis=1,
    )  # fmt: skip
    dx = np.empty((n, m))
    dx[:, :-1] = x[:, 1:] + f[:, :-1]
    dx[:, -1] = f[:, -1] + rho * (d * u + om) + zeta
    return dx, np.stack([rho, zeta, d, om], axis=1)


class ScipyCore(BatchedCore):
    """The batched core with every control step integrated by ``solve_ivp``, not the kernel."""

    def _integrate(self, u, t0, live):
        sc = self.scenario
        x_new, sig = self.x.copy(), np.zeros((self.n_envs, self.n_agents, 5))
        for e in range(self.n_envs):
            _, s4 = rhs_numpy(self, e, self.x[e], u[e], t0[e])
            sig[e, :, :4] = s4
            sig[e, :, 4] = s4[:, 0] * (s4[:, 2] * u[e] + s4[:, 3]) + s4[:, 1]
            if not live[e]:
                continue
            shape = self.x[e].shape

            def fun(t, y, e=e, shape=shape):
                return rhs_numpy(self, e, y.reshape(shape), u[e], t)[0].ravel()

            sol = solve_ivp(fun, (t0[e], t0[e] + sc.control_dt), self.x[e].ravel(), **TIGHT)
            x_new[e] = sol.y[:, -1].reshape(shape)
        return x_new, sig


def episode(cls, sc, seed: int, closed_loop: bool) -> np.ndarray:
    """True states ``(T+1, N, m)`` of one episode (NaN after a divergence)."""
    core = cls(sc, 1)
    obs = core.reset(seeds=[seed])
    ctl = controllers.make("adaptive-fuzzy", core) if closed_loop else None
    rng = np.random.default_rng(seed)
    xs = [core.x[0].copy()]
    for _ in range(sc.max_steps):
        if ctl is not None:
            a = np.asarray(ctl.act_batch(obs), np.float32).astype(float)
        else:
            a = rng.uniform(-0.3, 0.3, (1, sc.n_agents)).astype(np.float32).astype(float)
        res = core.step(a * sc.u_max)
        obs = res.obs
        if res.diverged[0]:
            xs.append(np.full_like(xs[0], np.nan))
            break
        xs.append(res.state[0].copy())
    out = np.full((sc.max_steps + 1, *xs[0].shape), np.nan)
    out[: len(xs)] = xs
    return out


def metric_change(m_h: np.ndarray, m_ref: np.ndarray) -> np.ndarray:
    """Per-seed change of one metric under the rule above (inf if finiteness differs)."""
    m_h, m_ref = np.asarray(m_h, float), np.asarray(m_ref, float)
    both_inf = np.isinf(m_h) & np.isinf(m_ref) & (np.sign(m_h) == np.sign(m_ref))
    with np.errstate(invalid="ignore"):
        rel = np.abs(m_h - m_ref) / np.maximum(np.abs(m_ref), METRIC_FLOOR)
    rel = np.where(both_inf, 0.0, rel)
    return np.where(np.isfinite(m_h) != np.isfinite(m_ref), np.inf, rel)


#: a setting is (integrator, h); the reference is RK4 at h = 1 ms and the finer step that
#: tells whether the reference itself is converged is RK4 at 0.5 ms (see below)
REF = ("rk4", 0.001)
FLOOR_H = ("rk4", 0.0005)


def parse_setting(text: str) -> tuple[str, float]:
    """``"rk6:0.01"`` -> ("rk6", 0.01); a bare ``h`` means RK4 (the study's first form)."""
    name, _, h = text.rpartition(":")
    return (name or "rk4", float(h))


def label(setting: tuple[str, float]) -> str:
    return f"{setting[0]} h = {setting[1] * 1e3:5.2f} ms"


def cost(setting: tuple[str, float], control_dt: float = 0.01) -> int:
    """Right-hand-side evaluations per control step."""
    from mas_envs.core.tableau import STAGES, method_code

    return int(STAGES[method_code(setting[0])]) * round(control_dt / setting[1])


def with_setting(sc, setting: tuple[str, float]):
    return sc.replace(integrator=setting[0], sim_dt=setting[1])


def _of(row: dict) -> tuple[str, float]:
    return (row["integrator"], row["h"])


def metrics_study(steps, presets, policies, seeds: int, log=print) -> list[dict]:
    """One row per (preset, policy, h): the largest change of each metric over the seeds.

    Per seed, the rule applies when the run is *determined* by the integration: it does not
    diverge and h = 0.5 ms moves none of its metrics by more than RULE from h = 1 ms (else no
    step reproduces it to RULE: a loop that amplifies the float32 rounding of its actions).
    Every seed whose outcome h = 0.5 ms does not move (all its metric changes <= RULE, a
    diverged seed included) must keep its divergence outcome (``same_divergence``;
    ``same_divergence_all`` over every seed). ``changes`` are over the determined seeds,
    ``changes_all`` over every seed, ``floor`` the h = 0.5 ms changes.
    """
    from training.evaluation.rollout import rollout
    from training.policy import load_policy

    names = controllers.list_controllers() + list(policies)
    rows = []
    for preset in presets:
        base = mas_envs.make_scenario(preset, random_init=True)
        for name in names:
            res = {}
            for h in [REF, FLOOR_H, *[h for h in steps if h != REF]]:
                pol = load_policy(policies[name]) if name in policies else name
                try:
                    ro = rollout(pol, with_setting(base, h), seeds, record_estimates=False)
                except ValueError as exc:  # e.g. smc-paper on a graph-mode preset, as compare
                    log(f"skip {name} on {preset}: {exc}")
                    break
                res[h] = (ro.metrics(), ro.diverged_step)
            if not res:
                continue
            ref, ref_div = res[REF]
            ch = {h: {k: metric_change(m[k], ref[k]) for k in STUDY_METRICS}
                  for h, (m, _) in res.items()}  # fmt: skip
            floor = np.max([ch[FLOOR_H][k] for k in STUDY_METRICS], axis=0)  # per seed
            settled = floor <= RULE  # the outcome (diverged or not) is determined
            determined = settled & ~ref["diverged"]
            for h in [h for h in res if h != REF]:
                m, div_step = res[h]
                same_div = bool(np.array_equal(m["diverged"][settled], ref["diverged"][settled]))
                det = {k: float(np.max(v[determined], initial=0.0)) for k, v in ch[h].items()}
                worst = max(det.values()) if same_div else float("inf")
                rows.append({
                    "preset": preset, "policy": name, "integrator": h[0], "h": h[1],
                    "worst": worst,
                    "changes": det, "changes_all": {k: float(np.max(v)) for k, v in ch[h].items()},
                    "determined_seeds": int(determined.sum()), "seeds": seeds,
                    "diverged": int(np.sum(m["diverged"])), "same_divergence": same_div,
                    "same_divergence_all": bool(np.array_equal(m["diverged"], ref["diverged"])),
                    "diverged_step": [int(s) for s in div_step],
                    "diverged_step_ref": [int(s) for s in ref_div],
                    "floor": float(np.max(floor)),
                })  # fmt: skip
                top = max(det, key=det.get)
                log(f"{preset:<22} {name:<24} {label(h)}  worst {worst:.1e} ({top}; "
                    f"{int(determined.sum())}/{seeds} seeds determined, floor "
                    f"{np.max(floor):.1e})  diverged {rows[-1]['diverged']}/{seeds}", flush=True)  # fmt: skip
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--steps",
        default="rk4:0.001,rk4:0.0025,rk4:0.005,rk6:0.005,rk6:0.01",
        help="settings INTEGRATOR:H (s), comma-separated; a bare H is RK4",
    )
    p.add_argument("--presets", default=",".join(mas_envs.list_scenarios()))
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--json")
    p.add_argument("--metrics", action="store_true", help="the §7-metric study (see above)")
    p.add_argument("--seeds", type=int, default=5, help="random initial states (--metrics)")
    p.add_argument("--policy", action="append", default=[], help="learned run dir (--metrics)")
    p.add_argument("--one-step-only", action="store_true", help="only the one-step table")
    args = p.parse_args(argv)
    steps = [parse_setting(h) for h in args.steps.split(",")]
    if args.one_step_only:
        one_step_study(steps, args.presets.split(","))
        return 0
    if args.metrics:
        return main_metrics(args, steps)
    rows = []
    t_start = time.perf_counter()
    for preset in args.presets.split(","):
        for closed in (True, False):
            base = mas_envs.make_scenario(preset)
            ref = episode(ScipyCore, base, args.seed, closed)
            for h in steps:
                x = episode(BatchedCore, with_setting(base, h), args.seed, closed)
                both = np.isfinite(ref) & np.isfinite(x)
                err = float(np.max(np.abs(x - ref)[both])) if both.any() else float("nan")
                valid = int(np.all(np.isfinite(ref), axis=(1, 2)).sum())
                rows.append({"preset": preset, "loop": "closed" if closed else "open",
                             "integrator": h[0], "h": h[1], "max_error": err,
                             "steps_compared": valid - 1})  # fmt: skip
                print(f"{preset:<22} {rows[-1]['loop']:<6} {label(h)}  "
                      f"max |x - x_ref| = {err:.2e}  ({valid - 1} steps)", flush=True)  # fmt: skip
    ok = [h for h in steps if all(r["max_error"] <= TOLERANCE for r in rows
                                  if _of(r) == h and r["loop"] == "closed")]  # fmt: skip
    best = min(ok, key=cost) if ok else None
    print(f"\ncheapest setting keeping every preset within {TOLERANCE:g} in closed loop: {best}")
    print(f"({time.perf_counter() - t_start:.0f} s)")
    if args.json:
        write_json(args.json, {"benchmark": "accuracy", "tolerance": TOLERANCE, "seed": args.seed,
                       "rows": rows, "largest_h_within_tolerance": best}, indent=2)  # fmt: skip
    return 0


#: the one-step rule: one control step within ONE_STEP_TOLERANCE of solve_ivp on the domain below
ONE_STEP_TOLERANCE = 1e-8


def _one_step(cls, sc, x, u, k) -> np.ndarray:
    """States after one control step of ``cls(sc, E)`` started at ``x`` at steps ``k``."""
    core = cls(sc, len(x))
    core.reset(seeds=list(range(len(x))))
    core.x, core.steps[:] = x.copy(), k
    return core.step(u).state


def one_step_study(steps, presets, n_cases: int = 24, seed: int = 0, log=print) -> list[dict]:
    """Largest |x_h - x_ref| after ONE control step, per preset and h, from random states
    |x| <= 1.5 and commands |u| <= u_max at random control instants (tests/test_kernel_accuracy.py's
    cases), plus the near-divergence states |x| <= 5 of that file at full command."""
    rng = np.random.default_rng(seed)
    large = np.array([[[3.0, -2.0], [-4.0, 5.0], [2.5, 2.5], [-0.1, 0.0]]])
    rows = []
    for preset in presets:
        sc = mas_envs.make_scenario(preset, random_init=True)
        n, m = sc.n_agents, sc.order
        x = rng.uniform(-1.5, 1.5, (n_cases, n, m))
        x[0, : min(n, 4), : min(m, 2)] = large[0, :n, :m]
        u = rng.uniform(-sc.u_max, sc.u_max, (n_cases, n))
        u[0] = np.resize([sc.u_max, -sc.u_max, 0.4 * sc.u_max, 0.0], n)
        k = rng.integers(0, sc.max_steps, n_cases)
        ref = _one_step(ScipyCore, sc, x, u, k)
        for h in steps:
            err = float(np.max(np.abs(_one_step(BatchedCore, with_setting(sc, h), x, u, k) - ref)))
            rows.append({"preset": preset, "integrator": h[0], "h": h[1], "max_error": err,
                         "cases": n_cases})  # fmt: skip
            log(f"{preset:<22} {label(h)}  one step: max |x - x_ref| = {err:.1e}")
    return rows


def main_metrics(args, steps) -> int:
    t_start = time.perf_counter()
    policies = {Path(p).name: p for p in args.policy}
    one = one_step_study(steps, args.presets.split(","))
    rows = metrics_study(steps, args.presets.split(","), policies, args.seeds)
    ok = [h for h in steps if all(r["worst"] <= RULE for r in rows if _of(r) == h)
          and all(r["max_error"] <= ONE_STEP_TOLERANCE for r in one if _of(r) == h)]  # fmt: skip
    best = min(ok, key=cost) if ok else None
    loose = [r for r in rows if _of(r) == FLOOR_H and r["determined_seeds"] < r["seeds"]]
    for r in loose:
        print(f"  {r['preset']} / {r['policy']}: {r['seeds'] - r['determined_seeds']} seed(s) "
              f"not determined (diverged or h = 0.5 ms moves a metric by {r['floor']:.1e})")  # fmt: skip
    print(f"\ncheapest setting (RHS evaluations per control step) keeping every metric within "
          f"{RULE:g} of RK4 at h = 1 ms and one step within "
          f"{ONE_STEP_TOLERANCE:g} of solve_ivp: {best}")  # fmt: skip
    for h in [h for h in steps if any(_of(r) == h for r in rows)]:
        w = max((r for r in rows if _of(r) == h), key=lambda r: r["worst"])
        wa = max((r for r in rows if _of(r) == h), key=lambda r: max(r["changes_all"].values()))
        print(f"  {label(h)} ({cost(h)} evaluations): worst {w['worst']:.2e} ({w['preset']}, "
              f"{w['policy']}); "
              f"over every seed {max(wa['changes_all'].values()):.2e} ({wa['preset']}, "
              f"{wa['policy']})")  # fmt: skip
    print(f"({time.perf_counter() - t_start:.0f} s)")
    if args.json:
        write_json(args.json, {"benchmark": "accuracy-metrics", "rule": RULE, "floor": METRIC_FLOOR,
                       "seeds": args.seeds, "random_init": True, "policies": list(policies),
                       "floor_h": FLOOR_H, "one_step_tolerance": ONE_STEP_TOLERANCE,
                       "one_step": one,
                       "rows": rows, "largest_h_within_rule": best}, indent=2)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
