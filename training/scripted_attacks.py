"""The scripted attacks of a budget: the baseline a learned attacker is measured against.

Each is a waveform of time alone, the same for every follower, as actions of the adversary
game (``a ∈ [-1, 1]³``: Γ_i/Γ̄, Ω_i/Ω̄, jam), so it goes through exactly the channels and the
budget enforcement a learned attacker acts through. For a budget the grid holds, on every
channel combination it allows (the sensor alone; with an injection bound also the injection
alone and both together):

* ``const+`` / ``const-``: the bound held all episode;
* ``sin@f`` / ``square@f``: ``sin(2π f t)`` and its sign, at f in :data:`FREQUENCIES` Hz;
* ``paper``: the paper's deception shape ``sin(t)·cos(2t)`` (peak 1, at t = π/2) at the full
  bound, all episode rather than only on 10–18 s.

With a DoS duty, each also runs with the jam ``late`` (on while ``t ≥ (1 − duty)·T``: the duty
spent where the steady-state error is measured), and the jam alone runs ``early``
(from t = 0 until the duty is spent) and ``late``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mas_envs.adversary.budget import AttackBudget

#: the frequency grid (Hz) of the sinusoids and square waves
FREQUENCIES = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)

Waveform = Callable[[np.ndarray, int], np.ndarray]


def _shapes() -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    shapes: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        "const+": lambda t: np.ones_like(t),
        "const-": lambda t: -np.ones_like(t),
        "paper": lambda t: np.sin(t) * np.cos(2 * t),
    }
    for f in FREQUENCIES:
        shapes[f"sin@{f:g}"] = lambda t, f=f: np.sin(2 * np.pi * f * t)
        shapes[f"square@{f:g}"] = lambda t, f=f: np.where(np.sin(2 * np.pi * f * t) >= 0, 1.0, -1.0)
    return shapes


def _waveform(shape, sensor: bool, injection: bool, jam: Callable | None) -> Waveform:
    def waveform(t: np.ndarray, n_agents: int) -> np.ndarray:
        s = shape(np.asarray(t, float)) if shape is not None else np.zeros(np.shape(t))
        a = np.zeros((len(t), n_agents, 3))
        a[..., 0] = s[:, None] if sensor else 0.0
        a[..., 1] = s[:, None] if injection else 0.0
        a[..., 2] = (jam(t) if jam is not None else -np.ones(np.shape(t)))[:, None]
        return a

    return waveform


def scripted_attacks(budget: AttackBudget, duration: float) -> dict[str, Waveform]:
    """The scripted grid of ``budget`` (module docstring) for episodes of ``duration`` s:
    name -> waveform ``(t (E,), N) -> (E, N, 3)``."""
    combos = [("sensor", True, False)]
    if budget.injection > 0:
        combos += [("injection", False, True), ("sensor+injection", True, True)]
    jams: dict[str, Callable | None] = {"": None}
    if budget.duty > 0:
        start = (1.0 - budget.duty) * duration
        jams["+jam-late"] = lambda t: np.where(np.asarray(t) >= start - 1e-9, 1.0, -1.0)
    out: dict[str, Waveform] = {}
    for shape_name, shape in _shapes().items():
        for combo, sensor, injection in combos:
            for jam_name, jam in jams.items():
                out[f"{combo}:{shape_name}{jam_name}"] = _waveform(shape, sensor, injection, jam)
    if budget.duty > 0:
        out["jam:early"] = _waveform(None, False, False, lambda t: np.ones(np.shape(t)))
        out["jam:late"] = _waveform(None, False, False, jams["+jam-late"])
    return out


def scripted_attack(budget: AttackBudget, duration: float, name: str) -> Waveform:
    """The scripted attack ``name`` of ``budget``'s grid; ``KeyError`` with the allowed names."""
    grid = scripted_attacks(budget, duration)
    if name not in grid:
        raise KeyError(f"scripted attack {name!r} is not in budget {budget.name!r}'s grid; "
                       f"allowed: {', '.join(grid)}")  # fmt: skip
    return grid[name]
