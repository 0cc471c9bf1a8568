"""Integration error against scipy's ``solve_ivp`` versus the RK4 step h, for every preset.

For each preset and each ``h`` (``sim_dt``) the batched core runs one episode (20 s) twice:
closed loop under ``adaptive-fuzzy`` and open loop under random actions (seeded, held over each
control step). The reference runs the same episode with every control step integrated by
``solve_ivp(DOP853, rtol=1e-10, atol=1e-12)`` on a right-hand side evaluated in numpy from the
scenario's compiled term tables (``ScipyCore``), so the only difference is the integrator.
Reported: the largest |x_h - x_ref| over followers, states and time (until the first
divergence, if any), and the default ``h`` this supports — the largest one that keeps every
preset within 1e-6 in closed loop.

Usage: ``python benchmarks/accuracy.py [--steps 1e-3,2e-3,5e-3,1e-2] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.integrate import solve_ivp

import controllers
import mas_envs
from mas_envs.core.batched import BatchedCore

TIGHT = dict(method="DOP853", rtol=1e-10, atol=1e-12)
TOLERANCE = 1e-6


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
    """The batched core with every control step integrated by ``solve_ivp`` instead of RK4."""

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


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", default="0.001,0.002,0.0025,0.005,0.01", help="h values (s)")
    p.add_argument("--presets", default=",".join(mas_envs.list_scenarios()))
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--json")
    args = p.parse_args(argv)
    steps = [float(h) for h in args.steps.split(",")]
    rows = []
    t_start = time.perf_counter()
    for preset in args.presets.split(","):
        for closed in (True, False):
            base = mas_envs.make_scenario(preset)
            ref = episode(ScipyCore, base, args.seed, closed)
            for h in steps:
                x = episode(BatchedCore, base.replace(sim_dt=h), args.seed, closed)
                both = np.isfinite(ref) & np.isfinite(x)
                err = float(np.max(np.abs(x - ref)[both])) if both.any() else float("nan")
                valid = int(np.all(np.isfinite(ref), axis=(1, 2)).sum())
                rows.append({"preset": preset, "loop": "closed" if closed else "open",
                             "h": h, "max_error": err, "steps_compared": valid - 1})  # fmt: skip
                print(f"{preset:<22} {rows[-1]['loop']:<6} h = {h * 1e3:5.2f} ms  "
                      f"max |x - x_ref| = {err:.2e}  ({valid - 1} steps)", flush=True)  # fmt: skip
    ok = [h for h in steps if all(r["max_error"] <= TOLERANCE for r in rows
                                  if r["h"] == h and r["loop"] == "closed")]  # fmt: skip
    best = max(ok) if ok else None
    print(f"\nlargest h keeping every preset within {TOLERANCE:g} in closed loop: {best}")
    print(f"({time.perf_counter() - t_start:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"benchmark": "accuracy", "tolerance": TOLERANCE, "seed": args.seed,
                       "rows": rows, "largest_h_within_tolerance": best}, f, indent=2)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
