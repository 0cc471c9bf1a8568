"""Figures reproducing the paper's Figures 3–17 and Table 2 from recorded rollouts.

Every ``plot_*`` function writes one PNG and returns its path; :func:`paper_figures` writes
every figure it can from ``runs[scenario_name][controller_name]`` (a :class:`Rollout` each)
and skips the ones whose scenario, controller or recorded data is missing. Trajectories show
the first seed of each rollout. Figures are drawn on :class:`matplotlib.figure.Figure` with
the Agg canvas, so nothing touches pyplot's global state (headless-safe). The default
controller is ``adaptive-fuzzy`` (docs/model.md §6.3), else the first controller present.

Paper figure → file (``<sc>`` = scenario name):

=========  =====================================  =============================================
paper      file                                   content
=========  =====================================  =============================================
Fig. 3     ``fig03_membership.png``               11 Gaussian MFs, centres -5..5, σ = 1
Fig. 4     ``fig04_tracking_<sc>.png``            y_r vs y_i, one panel per controller (every
                                                  scenario present; paper: nominal, fault-attack)
Fig. 5     ``fig05_input_nominal.png``            u_i commanded / applied, paper-nominal
Fig. 6     ``fig06_input_fault_attack.png``       u_i commanded / applied, paper-fault-attack
Fig. 7     ``fig07_gain_fault.png``               ρ_i(t), paper-fault-attack
Fig. 8     ``fig08_bias_fault.png``               ζ_i(t), paper-fault-attack
Fig. 9     ``fig09_deception.png``                Γ_i(t) on state 1, attack window shaded
Fig. 10    ``fig10_fuzzy_f1.png``                 f̂_i1 vs true f_i1, adaptive-fuzzy, fault-attack
Fig. 11    ``fig11_fuzzy_f2.png``                 f̂_i2 vs true f_i2, adaptive-fuzzy, fault-attack
Fig. 12    ``fig12_surface_nominal.png``          z_i1, z_i2 (adaptive-fuzzy), s_i (smc-paper)
Fig. 13    ``fig13_surface_fault_attack.png``     same on paper-fault-attack
Fig. 14    ``fig14_x1_nominal.png``               x_i1 and y_r, paper-nominal
Fig. 15    ``fig15_x1_fault_attack.png``          x_i1 and y_r, paper-fault-attack
Fig. 16    ``fig16_x2_nominal.png``               x_i2 and ẏ_r, paper-nominal
Fig. 17    ``fig17_x2_fault_attack.png``          x_i2 and ẏ_r, paper-fault-attack
Table 2    ``table2_metrics.png``                 team ST / SSE / CE per controller per scenario
=========  =====================================  =============================================

Shaded bands on fault-attack time plots are the scenario's sensor-deception windows.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from controllers.fuzzy import PAPER_CENTRES, PAPER_SIGMA, gaussian_membership
from mas_envs import Scenario
from mas_envs.core.plant import evaluate_f
from mas_envs.files import safe_name
from training.evaluation.rollout import Rollout

NOMINAL, FAULT_ATTACK = "paper-nominal", "paper-fault-attack"
DEFAULT_CONTROLLER = "adaptive-fuzzy"
SCENARIO_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3")
TIME = "Time (s)"


def follower_colour(i: int) -> str:
    """Colour of follower ``i`` (0-based), the same in every figure."""
    return f"C{i % 10}"


def _figure(n_panels: int = 1, ncols: int = 1, panel=(7.0, 3.2), sharex=True):
    nrows = math.ceil(n_panels / ncols)
    fig = Figure(figsize=(panel[0] * ncols, panel[1] * nrows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, list(axes[:n_panels])


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _scenario(run: Rollout) -> Scenario:
    return Scenario.from_dict(run.scenario)


def _attack_windows(run: Rollout) -> list[tuple[float, float]]:
    """Sensor-deception windows of the run's scenario clipped to its time range."""
    t0, t1 = float(run.t[0]), float(run.t[-1])
    out = []
    for atk in _scenario(run).attacks.sensor:
        lo, hi = max(atk.onset, t0), min(atk.end, t1)
        if hi > lo:
            out.append((lo, hi))
    return out


def _shade(ax, run: Rollout, label: str | None = "deception window") -> None:
    for j, (lo, hi) in enumerate(_attack_windows(run)):
        ax.axvspan(lo, hi, color="0.85", zorder=0, label=label if j == 0 else None)


def _followers(ax, t, data, fmt="-", label="follower", **kw) -> None:
    """One line per follower: ``data`` is ``(N, len(t))``."""
    for i, row in enumerate(data):
        lab = f"{label} {i + 1}" if label else None
        ax.plot(t, row, fmt, color=follower_colour(i), label=lab, **kw)


def _finish(ax, ylabel: str, legend: bool = True) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(fontsize=7, ncols=2, loc="best")


def _short(name: str) -> str:
    return name.replace("paper-", "").replace("-", "_")


# ---------------------------------------------------------------------------- figures
def plot_membership(path: str | Path, centres=PAPER_CENTRES, sigma: float = PAPER_SIGMA) -> Path:
    """Fig. 3: Gaussian membership functions μ_l(v) (eq. 5.3)."""
    v = np.linspace(min(centres) - 5 * sigma, max(centres) + 5 * sigma, 801)
    mu = gaussian_membership(v, centres, sigma)
    fig, (ax,) = _figure()
    for j in range(mu.shape[1]):
        ax.plot(
            v,
            mu[:, j],
            color=colormaps["tab20"](j % 20),
            label=rf"$\mu_{{{j + 1}}}$ (c={centres[j]:g})",
        )
    ax.set_xlabel("input v (state units)")
    ax.set_title(f"Gaussian membership functions: {len(centres)} sets, σ = {sigma:g}")
    ax.legend(fontsize=7, ncols=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    _finish(ax, r"membership $\mu_l(v)$", legend=False)
    return _save(fig, path)


def plot_tracking(controllers: dict[str, Rollout], scenario: str, path: str | Path) -> Path:
    """Fig. 4: leader y_r vs follower outputs y_i, one panel per controller."""
    fig, axes = _figure(len(controllers), ncols=2 if len(controllers) > 1 else 1)
    for ax, (name, run) in zip(axes, controllers.items()):
        _shade(ax, run)
        ax.plot(run.t, run.y_r, "k--", lw=2, label=r"leader $y_r$")
        _followers(ax, run.t, run.output[0], label=r"$y_i$, follower")
        ax.set_title(f"{scenario} — {name}" + (" (diverged)" if run.diverged[0] else ""))
        ax.set_xlabel(TIME)
        _finish(ax, "output y (state units)", legend=ax is axes[0])
    fig.suptitle(f"Leader vs follower outputs, {scenario}, seed {run.seeds[0]}")
    return _save(fig, path)


def plot_inputs(run: Rollout, scenario: str, controller: str, path: str | Path) -> Path:
    """Figs. 5/6: commanded u_i (solid) and applied u_i^applied (dashed)."""
    fig, (ax,) = _figure(panel=(8.0, 4.0))
    _shade(ax, run)
    t = run.t[:-1]
    _followers(ax, t, run.u_commanded[0], label=r"$u_i$ commanded, follower", lw=1.2)
    _followers(ax, t, run.u_applied[0], "--", label=None, lw=1.0, alpha=0.8)
    ax.plot([], [], "k--", label="applied (dashed)")
    ax.set_xlabel(TIME)
    ax.set_title(f"Control inputs — {scenario}, {controller}, seed {run.seeds[0]}")
    _finish(ax, "control input u (plant input units)")
    return _save(fig, path)


def plot_signal(run: Rollout, key: str, ylabel: str, title: str, path: str | Path) -> Path:
    """Figs. 7/8: a per-follower fault signal ``run.signals[key]`` (S, N, T)."""
    fig, (ax,) = _figure()
    _shade(ax, run)
    _followers(ax, run.t[:-1], run.signals[key][0])
    ax.set_xlabel(TIME)
    ax.set_title(title)
    _finish(ax, ylabel)
    return _save(fig, path)


def plot_deception(run: Rollout, scenario: str, path: str | Path) -> Path:
    """Fig. 9: Γ_i(t) on state 1 (x̄_i1 = (1 + Γ_i) x_i1), attack window shaded."""
    fig, (ax,) = _figure()
    _shade(ax, run, label="attack window")
    gamma = run.signals["sensor_gain"][0, :, 0]
    n = gamma.shape[0]
    for i, row in enumerate(gamma):  # identical curves stay visible: widest drawn first
        ax.plot(run.t, row, color=follower_colour(i), lw=1.0 + 1.5 * (n - 1 - i) / max(n - 1, 1),
                label=f"follower {i + 1}")  # fmt: skip
    wins = ", ".join(f"{lo:g}–{hi:g} s" for lo, hi in _attack_windows(run)) or "none in range"
    ax.set_xlabel(TIME)
    ax.set_title(rf"Sensor deception $\Gamma_i(t)$ on $x_{{i1}}$ — {scenario} (window {wins})")
    _finish(ax, r"deception gain $\Gamma_i(t)$ (–)")
    return _save(fig, path)


def plot_fuzzy_approximation(run: Rollout, k: int, scenario: str, controller: str, path) -> Path:
    """Figs. 10/11: f̂_ik (at the measured state) vs the true f_ik on the true state."""
    sc = _scenario(run)
    f_hat = run.estimates["f_hat"][0, :, k - 1]  # (N, T)
    x = np.moveaxis(run.state[0, :, :, :-1], 1, -1)  # (N, T, m), state at each step's start
    n = f_hat.shape[0]
    fig, axes = _figure(n, ncols=2 if n > 1 else 1, panel=(6.0, 2.8))
    with np.errstate(invalid="ignore", over="ignore"):
        true = [evaluate_f(sc.plant, i + 1, k, x[i]) for i in range(n)]
    for i, ax in enumerate(axes):
        _shade(ax, run, label="deception window" if i == 0 else None)
        ax.plot(
            run.t[:-1],
            true[i],
            color=follower_colour(i),
            lw=1.8,
            label=f"true $f_{{{i + 1}{k}}}(x)$",
        )
        ax.plot(run.t[:-1], f_hat[i], "k--", lw=1.0, label=rf"$\hat f_{{{i + 1}{k}}}(\bar x)$")
        ax.set_title(f"follower {i + 1}", fontsize=9)
        ax.set_xlabel(TIME)
        _finish(ax, f"$f_{{i{k}}}$ (state-{k} rate units)")
    fig.suptitle(
        f"Fuzzy approximation of $f_{{i{k}}}$ — {scenario}, {controller}, seed {run.seeds[0]}\n"
        r"$\hat f$ is evaluated at the measured state $\bar x$, the true $f$ at the true state $x$, "
        "so they differ in the shaded deception window even for a perfect approximator",
        fontsize=10,
    )  # fmt: skip
    return _save(fig, path)


def plot_surfaces(afz: Rollout | None, smc: Rollout | None, scenario: str, path, names=()) -> Path:
    """Figs. 12/13: backstepping errors z_ik (adaptive-fuzzy) and sliding variable s_i (smc)."""
    panels = []
    if afz is not None:
        z = afz.estimates["z"][0]  # (N, m, T)
        panels += [(afz, z[:, k], rf"$z_{{i{k + 1}}}$", names[0]) for k in range(z.shape[1])]
    if smc is not None:
        panels.append((smc, smc.estimates["s"][0], r"$s_i$", names[1]))
    fig, axes = _figure(len(panels))
    for ax, (run, data, sym, ctrl) in zip(axes, panels):
        _shade(ax, run)
        ax.axhline(0.0, color="k", lw=0.6)
        _followers(ax, run.t[:-1], data)
        ax.set_title(f"{sym} — {ctrl}")
        _finish(ax, f"{sym} (state units)", legend=ax is axes[0])
    axes[-1].set_xlabel(TIME)
    fig.suptitle(f"Error surfaces — {scenario}, seed {panels[0][0].seeds[0]}")
    return _save(fig, path)


def plot_state(run: Rollout, k: int, scenario: str, controller: str, path: str | Path) -> Path:
    """Figs. 14–17: true state x_ik of every follower and the leader's (k-1)-th derivative."""
    lead = _scenario(run).reference.derivatives(run.t, k)[:, k - 1]
    fig, (ax,) = _figure(panel=(8.0, 3.8))
    _shade(ax, run)
    ax.plot(
        run.t, lead, "k--", lw=2, label="leader " + ("$y_r$" if k == 1 else rf"$y_r^{{({k - 1})}}$")
    )
    _followers(ax, run.t, run.state[0, :, k - 1])
    ax.set_xlabel(TIME)
    ax.set_title(f"$x_{{i{k}}}$ — {scenario}, {controller}, seed {run.seeds[0]}")
    _finish(ax, f"$x_{{i{k}}}$ (state units)")
    return _save(fig, path)


METRICS = (
    ("team_settling_time", "team settling time (s)", "never settles"),
    ("team_steady_state_error", "team SSE max|e| on [T_ss, T]", "diverged"),
    ("team_control_effort", r"team CE $\sqrt{\int u^2 dt}$", "diverged"),
)


def plot_metrics_summary(runs: dict[str, dict[str, Rollout]], path, t_ss: float = 10.0) -> Path:
    """Table 2: team ST, SSE, CE (mean ± std over seeds, seeds as dots) per controller and
    scenario; ``inf`` is a hatched bar to the axis top. T_ss = min(t_ss, T/2) per run."""
    scen = [s for s in runs if runs[s]]
    ctrls = list(dict.fromkeys(c for s in scen for c in runs[s]))
    vals = {
        (s, c): run.metrics(t_ss=min(t_ss, 0.5 * float(run.t[-1])))
        for s in scen
        for c, run in runs[s].items()
    }
    fig, axes = _figure(len(METRICS), panel=(max(6.0, 1.3 * len(ctrls) * max(1, len(scen)) ** 0.5), 3.0),
                        sharex=False)  # fmt: skip
    width = 0.8 / max(len(scen), 1)
    for ax, (key, ylabel, inf_label) in zip(axes, METRICS):
        finite = [v for m in vals.values() for v in np.asarray(m[key]).ravel() if np.isfinite(v)]
        top = 1.2 * max(finite) if finite and max(finite) > 0 else 1.0
        for j, s in enumerate(scen):
            col = SCENARIO_COLOURS[j % len(SCENARIO_COLOURS)]
            for ci, c in enumerate(ctrls):
                if (s, c) not in vals:
                    continue
                v = np.asarray(vals[(s, c)][key], dtype=float).ravel()
                x = ci - 0.4 + width * (j + 0.5)
                n_inf = int(np.isinf(v).sum())
                fin = v[np.isfinite(v)]
                if n_inf:
                    ax.bar(x, top, width, color="white", edgecolor=col, hatch="///", lw=1.2)
                    txt = inf_label + (f" ({n_inf}/{v.size})" if v.size > 1 else "")
                    ax.text(x, 0.5 * top, txt, rotation=90, ha="center", va="center", fontsize=7,
                            bbox={"facecolor": "white", "edgecolor": "none", "pad": 1.5})  # fmt: skip
                elif fin.size:
                    err = fin.std() if fin.size > 1 else None
                    ax.bar(x, fin.mean(), width, yerr=err, color=col, capsize=3)
                    ax.plot(np.full(fin.size, x), fin, "k.", ms=3)
        ax.set_ylim(0.0, top)
        ax.set_xticks(range(len(ctrls)), ctrls, fontsize=8)
        _finish(ax, ylabel, legend=False)
    for j, s in enumerate(scen):
        axes[0].bar(np.nan, 0, color=SCENARIO_COLOURS[j % len(SCENARIO_COLOURS)], label=s)
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle(
        f"Team metrics per controller and scenario (docs/model.md §7; T_ss = min({t_ss:g} s, T/2))"
    )
    return _save(fig, path)


# ---------------------------------------------------------------------------- driver
def _default(controllers: dict[str, Rollout], need: str | None = None) -> str | None:
    """The default controller's name, else the first present (having estimate ``need``)."""
    names = [DEFAULT_CONTROLLER] + [c for c in controllers if c != DEFAULT_CONTROLLER]
    for c in names:
        if c in controllers and (need is None or need in controllers[c].estimates):
            return c
    return None


def paper_figures(runs: dict[str, dict[str, Rollout]], out_dir: str | Path) -> list[Path]:
    """Write every figure the data allows into ``out_dir``; return the paths written."""
    out = Path(out_dir)
    runs = {s: dict(c) for s, c in runs.items() if c}
    written = [plot_membership(out / "fig03_membership.png")]
    for s, ctrls in runs.items():
        written.append(plot_tracking(ctrls, s, out / f"fig04_tracking_{safe_name(s)}.png"))
    for s, (fin, fsurf, fx1, fx2) in {
        NOMINAL: ("fig05_input_nominal", "fig12_surface_nominal", "fig14_x1_nominal", "fig16_x2_nominal"),
        FAULT_ATTACK: ("fig06_input_fault_attack", "fig13_surface_fault_attack",
                       "fig15_x1_fault_attack", "fig17_x2_fault_attack"),
    }.items():  # fmt: skip
        ctrls = runs.get(s, {})
        c = _default(ctrls)
        if c is None:
            continue
        run = ctrls[c]
        written.append(plot_inputs(run, s, c, out / f"{fin}.png"))
        for k, stem in ((1, fx1), (2, fx2)):
            if run.state.shape[2] >= k:
                written.append(plot_state(run, k, s, c, out / f"{stem}.png"))
        cz = _default(ctrls, need="z")
        smc = ctrls.get("smc-paper")
        smc = smc if smc is not None and "s" in smc.estimates else None
        if cz is not None or smc is not None:
            afz = ctrls[cz] if cz is not None else None
            written.append(
                plot_surfaces(afz, smc, s, out / f"{fsurf}.png", names=(cz, "smc-paper"))
            )
    ctrls = runs.get(FAULT_ATTACK, {})
    c = _default(ctrls)
    if c is not None:
        run = ctrls[c]
        title = f"— {FAULT_ATTACK}, {c}, seed {run.seeds[0]}"
        if "gain_fault" in run.signals:
            written.append(plot_signal(run, "gain_fault", r"gain fault $\rho_i(x_i, t)$ (–)",
                                       rf"Actuator gain fault $\rho_i$ {title}", out / "fig07_gain_fault.png"))  # fmt: skip
        if "bias_fault" in run.signals:
            written.append(plot_signal(run, "bias_fault", r"bias fault $\zeta_i(t)$ (input units)",
                                       rf"Actuator bias fault $\zeta_i$ {title}", out / "fig08_bias_fault.png"))  # fmt: skip
        if "sensor_gain" in run.signals:
            written.append(plot_deception(run, FAULT_ATTACK, out / "fig09_deception.png"))
    cf = _default(ctrls, need="f_hat")
    if cf is not None:
        run = ctrls[cf]
        for k in range(1, min(run.estimates["f_hat"].shape[2], 2) + 1):
            path = out / f"fig{9 + k}_fuzzy_f{k}.png"
            written.append(plot_fuzzy_approximation(run, k, FAULT_ATTACK, cf, path))
    if runs:
        written.append(plot_metrics_summary(runs, out / "table2_metrics.png"))
    return written


def plot_scorecard(card: dict, path) -> Path:
    """The benchmark's per-task success rates, methods side by side (bars), each method's
    headline score in the legend."""
    methods = list(card["methods"])
    tasks = list(next(iter(card["methods"].values()))["tasks"]) if methods else []
    fig, (ax,) = _figure(1, panel=(max(8.0, 0.9 * len(tasks) + 2), 4.2))
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(tasks))
    for k, name in enumerate(methods):
        m = card["methods"][name]
        rates = [m["tasks"][t]["success_rate"] for t in tasks]
        ax.bar(x + (k - (len(methods) - 1) / 2) * width, rates, width,
               label=f"{name} ({m['score']:.2f})")  # fmt: skip
    ax.set_xticks(x, tasks, rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"Benchmark {card['suite']}: success rate per task (score in the legend)")
    _finish(ax, "success rate")
    return _save(fig, path)
