"""The grid of a robustness sweep: axes over scenario fields, and the cells they span.

An axis is written ``PATH=LO:HI:N`` (``N`` evenly spaced values from ``LO`` to ``HI``, ends
included) or ``PATH=v1,v2,...`` (the values as given), ``PATH`` a scenario field as
:meth:`mas_envs.Scenario.replace` takes it (``faults.gain[0].value``,
``attacks.dos.duty_cycle``). A cell is one value per axis; its scenario is the base scenario
with those overrides (:meth:`Grid.scenario`), so a cell is exactly what ``mas-envs compare
--set PATH=VALUE ...`` runs.

Severity: each axis has a *mild end*, the end nearer the value at which the field has no effect
— 1 for multiplicative gains (loss of effectiveness ρ, a channel gain d), 0 for everything else
(amplitudes, biases, injections, duty cycles). Robustness margins are measured from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mas_envs import Scenario, make_scenario
from mas_envs.config.validation import ConfigError
from mas_envs.scenario import read_override
from training.evaluation.budget import MAX_AXIS_POINTS, check_episodes

#: fields whose no-effect value is 1 (a multiplicative gain); every other field's is 0
NEUTRAL_ONE = ("faults.gain[", "attacks.channel[")
_GAIN_FIELDS = ("value", "base", "gain", "before", "after")


class SweepError(ConfigError):
    """A sweep that cannot run as asked (raised before anything is computed or written)."""


@dataclass(frozen=True)
class Axis:
    """One swept field: ``path`` and its ``values`` (floats, in the order given)."""

    path: str
    values: tuple[float, ...]

    @classmethod
    def parse(cls, text: str) -> Axis:
        """``"PATH=LO:HI:N"`` or ``"PATH=v1,v2,..."``."""
        path, sep, spec = str(text).partition("=")
        path, spec = path.strip(), spec.strip()
        if not sep or not path or not spec:
            raise SweepError(
                f"--axis {text!r} is not of the form PATH=LO:HI:N or PATH=v1,v2,... "
                "(e.g. faults.gain[0].value=0.05:1:24)"
            )
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise SweepError(f"--axis {text!r}: a range is LO:HI:N (three parts)")
            lo, hi = (_number(p, text, what) for p, what in zip(parts[:2], ("LO", "HI")))
            n = _count(parts[2], text)
            if lo > hi:
                raise SweepError(f"--axis {text!r}: LO = {lo:g} > HI = {hi:g}; write LO <= HI")
            if n > 1 and lo == hi:
                raise SweepError(f"--axis {text!r}: LO = HI gives one value; use N = 1")
            values = tuple(float(v) for v in np.linspace(lo, hi, n))
        else:
            values = tuple(_number(v, text, "value") for v in spec.split(","))
            if len(set(values)) != len(values):
                raise SweepError(f"--axis {text!r}: a value is repeated")
        return cls(path, values)

    def __len__(self) -> int:
        return len(self.values)

    @property
    def neutral(self) -> float:
        """The field's no-effect value (module docstring)."""
        last = self.path.rsplit(".", 1)[-1]
        return 1.0 if self.path.startswith(NEUTRAL_ONE) and last in _GAIN_FIELDS else 0.0

    def severity_order(self) -> np.ndarray:
        """Indices of ``values`` from the mild end to the severe end."""
        v = np.asarray(self.values)
        return np.argsort(np.abs(v - self.neutral), kind="stable")

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "values": list(self.values)}


def _number(text: str, axis: str, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise SweepError(f"--axis {axis!r}: {what} {text.strip()!r} is not a number") from None
    if not math.isfinite(x):
        raise SweepError(f"--axis {axis!r}: {what} {text.strip()!r} is not finite")
    return x


def _count(text: str, axis: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise SweepError(f"--axis {axis!r}: N = {text.strip()!r} is not an integer") from None
    if n < 1:
        raise SweepError(f"--axis {axis!r}: N = {n} is not allowed; N >= 1 values")
    if n > MAX_AXIS_POINTS:
        raise SweepError(
            f"--axis {axis!r}: N = {n:,} values; an axis has at most {MAX_AXIS_POINTS:,}"
        )
    return n


class Grid:
    """The cells spanned by ``axes`` over the ``base`` scenario (row-major: the last axis
    varies fastest)."""

    def __init__(self, base: str | Scenario, axes: list[Axis], random_init: bool = False):
        if not axes:
            raise SweepError("a sweep needs at least one --axis")
        paths = [a.path for a in axes]
        if len(set(paths)) != len(paths):
            raise SweepError(f"an axis path is given twice: {paths}")
        try:
            self.base = make_scenario(base, **({"random_init": True} if random_init else {}))
        except (ValueError, TypeError) as exc:
            raise SweepError(f"scenario {base!r}: {exc}") from None
        self.axes = list(axes)
        data = self.base.to_dict()
        for axis in self.axes:
            try:
                current = read_override(data, axis.path)
            except (ValueError, TypeError) as exc:
                raise SweepError(f"--axis {axis.path}: {exc}") from None
            if isinstance(current, bool) or not isinstance(current, (int, float)):
                raise SweepError(
                    f"--axis {axis.path}: the field is {_kind(current)}, not a number; an axis "
                    "sweeps a numeric field (e.g. faults.gain[0].value, attacks.dos.duty_cycle)"
                )
        self.shape = tuple(len(a) for a in self.axes)
        check_episodes(
            math.prod(self.shape), f"a sweep grid of {' x '.join(map(str, self.shape))} cells"
        )
        self._cache: dict[int, Scenario] = {}
        for i in range(self.n_cells):  # every cell validated before any work
            try:
                self.scenario(i)
            except (ValueError, TypeError) as exc:
                raise SweepError(f"cell {self.overrides(i)}: {exc}") from None

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    def index(self, cell: int) -> tuple[int, ...]:
        return tuple(int(i) for i in np.unravel_index(cell, self.shape))

    def overrides(self, cell: int) -> dict[str, float]:
        """``{path: value}`` of ``cell``."""
        return {a.path: a.values[i] for a, i in zip(self.axes, self.index(cell))}

    def scenario(self, cell: int) -> Scenario:
        """The base scenario with ``cell``'s overrides (built once, then shared)."""
        sc = self._cache.get(cell)
        if sc is None:
            sc = self._cache[cell] = self.base.replace(**self.overrides(cell))
        return sc


def _kind(value: Any) -> str:
    if value is None:
        return "not set (null)"
    if isinstance(value, bool):
        return f"a true/false flag ({value})"
    if isinstance(value, (list, tuple)):
        return f"a list ({value})"
    if isinstance(value, dict):
        return "a group of fields"
    return f"{type(value).__name__} {value!r}"
