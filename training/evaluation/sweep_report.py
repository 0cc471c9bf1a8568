"""What a sweep writes from its results: the tidy CSV, per-cell aggregates, the robustness
summary (success-region area, worst cell, margins) and the maps.

``results`` arrays are ``(cells, seeds, columns)`` per method (``(methods, …)`` for all), the
columns :data:`training.evaluation.metrics.COLUMNS`, cells in the grid's row-major order.

- *success region*: the cells where at least ``success_fraction`` of the seeds succeed;
- *area*: the share of the grid's cells in it (every cell counts the same);
- *worst cell*: the lowest success rate, ties broken by the larger median steady-state error;
- *margin along an axis*: walking from the axis's mild end towards its severe end with the
  other axes at their mild ends, the last value still in the success region (``None`` when the
  mild end itself is outside it).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.files import safe_name
from training.evaluation.grid import Grid
from training.evaluation.metrics import COLUMNS

_COL = {c: j for j, c in enumerate(COLUMNS)}
_INT_COLUMNS = ("diverged", "success")


def _col(res: np.ndarray, name: str) -> np.ndarray:
    return res[..., _COL[name]]


def success_rate(res: np.ndarray) -> np.ndarray:
    """``(cells,)`` share of seeds that succeeded."""
    return _col(res, "success").mean(axis=1)


def aggregates(res: np.ndarray, grid: Grid, thr) -> dict[str, Any]:
    """Per-cell aggregates on the grid's shape (nested lists)."""
    shape = grid.shape
    out = {
        "success_rate": success_rate(res),
        "median_steady_state_error": np.median(_col(res, "steady_state_error"), axis=1),
        "median_settling_time": np.median(_col(res, "settling_time"), axis=1),
        "median_control_effort": np.median(_col(res, "control_effort"), axis=1),
        "diverged_fraction": _col(res, "diverged").mean(axis=1),
    }
    return {k: v.reshape(shape).tolist() for k, v in out.items()}


def summary(res: np.ndarray, grid: Grid, thr) -> dict[str, Any]:
    """Success-region area, worst cell and margins (module docstring)."""
    rate = success_rate(res)
    region = rate >= thr.success_fraction
    sse = np.median(_col(res, "steady_state_error"), axis=1)
    worst = min(range(grid.n_cells), key=lambda c: (rate[c], -sse[c], c))
    margins = {}
    region_nd = region.reshape(grid.shape)
    mild = [int(a.severity_order()[0]) for a in grid.axes]
    for k, axis in enumerate(grid.axes):
        idx = list(mild)
        last = None
        for i in axis.severity_order():
            idx[k] = int(i)
            if not region_nd[tuple(idx)]:
                break
            last = axis.values[int(i)]
        margins[axis.path] = last
    return {
        "success_region_pct": 100.0 * float(region.mean()),
        "worst_cell": {
            **grid.overrides(worst),
            "success_rate": float(rate[worst]),
            "median_steady_state_error": float(sse[worst]),
        },  # fmt: skip
        "margin": margins,
    }


def write_csv(path: Path, results: np.ndarray, grid: Grid, names: list[str]) -> None:
    """Tidy: one row per method × cell × seed; one column per axis and per metric. Floats are
    written in full (``repr``), so they read back exactly."""
    cols = list(_COL)
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["method", *(a.path for a in grid.axes), "seed", *cols])
        for m, name in enumerate(names):
            for cell in range(grid.n_cells):
                where = [repr(v) for v in grid.overrides(cell).values()]
                for seed in range(results.shape[2]):
                    row = results[m, cell, seed]
                    vals = [str(int(row[_COL[c]])) if c in _INT_COLUMNS else repr(float(row[_COL[c]]))
                            for c in cols]  # fmt: skip
                    w.writerow([name, *where, seed, *vals])


def markdown(data: dict, grid: Grid) -> str:
    """The summary table per method."""
    thr = data["arguments"]["thresholds"]
    seeds = data["arguments"]["seeds"]
    axes = grid.axes
    lines = [
        f"# Robustness sweep: {grid.base.name}",
        "",
        f"Grid {' × '.join(str(n) for n in grid.shape)} ({grid.n_cells} cells) × {len(seeds)} "
        f"seeds{' (random initial states)' if data['arguments']['random_init'] else ''}. "
        f"Success: no divergence, settling time ≤ {thr['st_max']:g} s (band {thr['delta']:g}) "
        f"and steady-state error ≤ {thr['sse_max']:g}; a cell is in the success region when "
        f"≥ {100 * thr['success_fraction']:g} % of its seeds succeed.",
        "",
        *(
            f"- axis `{a.path}`: {_values(a.values)} (mild end {a.values[a.severity_order()[0]]:g})"
            for a in axes
        ),  # fmt: skip
        "",
        "| method | success region (% of grid) | worst cell | "
        + " | ".join(f"margin along `{a.path}`" for a in axes)
        + " |",
        "|---|---|---|" + "---|" * len(axes),
    ]
    for name in data["methods"]:
        s = data["summary"][name]
        w = s["worst_cell"]
        cell = ", ".join(f"`{a.path}` = {w[a.path]:g}" for a in axes)
        worst = f"{cell}: {100 * w['success_rate']:.0f} % succeed, median SSE {_g(w['median_steady_state_error'])}"
        margins = [("none" if s["margin"][a.path] is None else f"{s['margin'][a.path]:g}")
                   for a in axes]  # fmt: skip
        lines.append(
            f"| {name} | {s['success_region_pct']:.1f} | {worst} | " + " | ".join(margins) + " |"
        )
    lines.append("")
    return "\n".join(lines)


def _values(v) -> str:
    return f"{len(v)} values {v[0]:g} … {v[-1]:g}" if len(v) > 4 else ", ".join(f"{x:g}" for x in v)


def _g(x) -> str:
    return x if isinstance(x, str) else f"{x:.3g}"


# ------------------------------------------------------------------------------ figures
def figures(results, grid: Grid, names, thr, diff, out: Path) -> list[str]:
    """PNG maps (two axes) or line plots (one axis) in ``out``; relative paths. Three or more
    axes: the data files only."""
    if len(grid.axes) > 2:
        return []
    import matplotlib

    matplotlib.use("Agg")
    from mas_envs.files import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    written = []

    def save(fig, name: str) -> None:
        import matplotlib.pyplot as plt

        atomic_write(out / name, lambda p: fig.savefig(p, dpi=110, metadata={"Software": None}))
        plt.close(fig)
        written.append(f"{out.name}/{name}")

    if len(grid.axes) == 1:
        save(_lines(results, grid, names, thr), "sweep_line.png")
        return written
    for m, name in enumerate(names):
        save(_maps(results[m], grid, name, thr), f"map_{safe_name(name)}.png")
    if diff:
        a, b = (names.index(n) for n in diff)
        save(
            _difference(results[a], results[b], grid, diff, thr),
            f"diff_{safe_name(diff[0])}__{safe_name(diff[1])}.png",
        )
    return written


def _edges(v) -> np.ndarray:
    v = np.asarray(v, float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _boundary(ax, grid: Grid, rate2d: np.ndarray, level: float) -> None:
    """The success boundary (success rate = ``level``) as a black contour."""
    if min(rate2d.shape) < 2 or rate2d.min() >= level or rate2d.max() < level:
        return
    ax.contour(grid.axes[1].values, grid.axes[0].values, rate2d, levels=[level - 1e-9],
               colors="k", linewidths=1.6)  # fmt: skip


def _maps(res, grid: Grid, name: str, thr):
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    y_ax, x_ax = grid.axes
    xe, ye = _edges(x_ax.values), _edges(y_ax.values)
    rate = success_rate(res).reshape(grid.shape)
    sse = np.median(_col(res, "steady_state_error"), axis=1).reshape(grid.shape)
    st = np.median(_col(res, "settling_time"), axis=1).reshape(grid.shape)
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.3), constrained_layout=True)
    sse_plot = np.where(np.isfinite(sse), np.clip(sse, 1e-2, 1e1), 1e1)
    panels = [
        (sse_plot, "median steady-state error (top colour: ≥ 10 or diverged)", dict(cmap="viridis", norm=LogNorm(1e-2, 1e1))),
        (np.where(np.isfinite(st), st, np.nan), "median settling time [s] (grey: never settles)",
         dict(cmap="magma_r", vmin=0, vmax=float(grid.base.duration))),
        (rate, f"success rate (black: {100 * thr.success_fraction:g} % boundary)",
         dict(cmap="RdYlGn", vmin=0, vmax=1)),
    ]  # fmt: skip
    for ax, (z, title, kw) in zip(axs, panels):
        ax.set_facecolor("0.75")
        mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(z), shading="flat", **kw)
        fig.colorbar(mesh, ax=ax)
        _boundary(ax, grid, rate, thr.success_fraction)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(x_ax.path)
        ax.set_ylabel(y_ax.path)
    fig.suptitle(f"{name} on {grid.base.name}")
    return fig


def _difference(res_a, res_b, grid: Grid, names, thr):
    import matplotlib.pyplot as plt

    y_ax, x_ax = grid.axes
    xe, ye = _edges(x_ax.values), _edges(y_ax.values)
    ra = success_rate(res_a).reshape(grid.shape)
    rb = success_rate(res_b).reshape(grid.shape)
    sa = np.median(_col(res_a, "steady_state_error"), axis=1).reshape(grid.shape)
    sb = np.median(_col(res_b, "steady_state_error"), axis=1).reshape(grid.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log10(np.clip(sa, 1e-3, 1e3) / np.clip(sb, 1e-3, 1e3))
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.3), constrained_layout=True)
    a, b = names
    panels = [
        (ra - rb, f"success rate: {a} − {b}\n(green: {a} better)", dict(cmap="PiYG", vmin=-1, vmax=1)),
        (ratio, f"log10 of median SSE ratio {a} / {b}\n(green: {a} better)", dict(cmap="PiYG_r", vmin=-1, vmax=1)),
    ]  # fmt: skip
    for ax, (z, title, kw) in zip(axs, panels):
        mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(z), shading="flat", **kw)
        fig.colorbar(mesh, ax=ax)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(x_ax.path)
        ax.set_ylabel(y_ax.path)
    fig.suptitle(f"{a} against {b} on {grid.base.name}")
    return fig


def _lines(results, grid: Grid, names, thr):
    import matplotlib.pyplot as plt

    (axis,) = grid.axes
    fig, axs = plt.subplots(1, 3, figsize=(15, 4), constrained_layout=True)
    for m, name in enumerate(names):
        res = results[m]
        sse = np.median(_col(res, "steady_state_error"), axis=1)
        st = np.median(_col(res, "settling_time"), axis=1)
        axs[0].plot(axis.values, np.where(np.isfinite(sse), sse, np.nan), "o-", label=name)
        axs[1].plot(axis.values, np.where(np.isfinite(st), st, np.nan), "o-", label=name)
        axs[2].plot(axis.values, success_rate(res), "o-", label=name)
    axs[0].set_yscale("log")
    axs[0].axhline(thr.sse_max, color="k", lw=0.8, ls="--")
    axs[1].axhline(thr.st_max, color="k", lw=0.8, ls="--")
    axs[2].axhline(thr.success_fraction, color="k", lw=0.8, ls="--")
    for ax, title in zip(
        axs, ("median steady-state error", "median settling time [s]", "success rate")
    ):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(axis.path)
    axs[2].legend(fontsize=8)
    fig.suptitle(f"sweep on {grid.base.name}")
    return fig
