"""The figure of ``mas-envs attack`` (:mod:`training.attack`): ``attack.png``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from training.evaluation.plots import _figure, _save


def _sse(summary: dict[str, Any]) -> tuple[float, float, float]:
    s = summary["steady_state_error"]
    return float(s["median"]), float(s["q25"]), float(s["q75"])


def plot_attack(result: dict[str, Any], scripted: dict[str, Any], path: str | Path,
                top: int = 8) -> Path:  # fmt: skip
    """Left: median team SSE (bars, IQR whiskers) with no attack, the ``top`` strongest
    scripted attacks and the learned attacker; right: the per-seed team SSE of the three."""
    fig, axes = _figure(2, ncols=2, panel=(6.0, 3.6), sharex=False)
    names = ["none", *result["scripted_ranking"][:top], "learned"]
    rows = [scripted[n] if n != "learned" else result["learned"] for n in names]
    med, lo, hi = (np.array(v) for v in zip(*(_sse(r) for r in rows)))
    finite = np.isfinite(med)
    cap = float(np.nanmax(np.where(np.isfinite(hi), hi, np.nan))) * 1.5 if finite.any() else 1.0
    shown = np.where(finite, med, cap)
    colours = ["0.6"] + ["C0"] * (len(names) - 2) + ["C3"]
    ax = axes[0]
    ax.bar(range(len(names)), shown, color=colours)
    err = np.vstack([np.clip(shown - lo, 0, None), np.clip(np.minimum(hi, cap) - shown, 0, None)])
    ax.errorbar(range(len(names)), shown, yerr=np.where(np.isfinite(err), err, 0), fmt="none",
                ecolor="k", lw=0.8)  # fmt: skip
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("team SSE (median, IQR)")
    ax.set_title(f"{result['defender']} · budget {result['budget']['name']}", fontsize=9)
    ax = axes[1]
    for j, (label, row) in enumerate((("no attack", result["no_attack"]),
                                      (f"scripted: {result['strongest_scripted']['name']}",
                                       result["strongest_scripted"]),
                                      ("learned", result["learned"]))):  # fmt: skip
        v = np.asarray(row["per_seed"]["steady_state_error"], float)
        v = np.where(np.isfinite(v), v, cap)
        ax.scatter(np.full(v.shape, j) + np.linspace(-0.15, 0.15, len(v)), v, s=10, label=label)
    ax.set_xticks([0, 1, 2], ["none", "scripted", "learned"])
    ax.set_yscale("log")
    ax.set_ylabel("team SSE per seed")
    ax.legend(fontsize=7)
    return _save(fig, path)
