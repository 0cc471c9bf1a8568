"""The scenario: one validated, frozen description of a simulation (docs/model.md §2, §8).

Build one with :func:`mas_envs.make_scenario` (named preset + overrides), from a dict with
:meth:`Scenario.from_dict` or from YAML with :meth:`Scenario.from_yaml`; save it back with
:meth:`Scenario.to_dict` / :meth:`Scenario.to_yaml` (an exact round trip). Every value is
checked on construction; errors name the field, the value and what is allowed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mas_envs.config.validation import (
    ScenarioError,
    UnknownFieldError,
    check_choice,
    check_range,
    from_data,
    parse_yaml,
    read_yaml,
    to_data,
    unknown_key_error,
)
from mas_envs.core.attacks import AttackConfig
from mas_envs.core.faults import FaultConfig
from mas_envs.core.graph import GraphConfig
from mas_envs.core.observation import observation_layout, observation_size
from mas_envs.core.plant import PlantConfig
from mas_envs.core.reference import ReferenceConfig
from mas_envs.core.tableau import INTEGRATORS

#: sanity bounds (a larger value is a typo, not a scenario: it would exhaust memory or time)
MAX_AGENTS = 10_000
MAX_SUBSTEPS = 1_000_000
MAX_STEPS = 1e9

PAPER_INITIAL_STATE = ((0.8, 0.0), (-0.6, 0.0), (0.3, 0.0), (-1.0, 0.0))


@dataclass(frozen=True)
class InitialState:
    """Start state. ``values`` (N×m; docs/model.md §8 paper default) unless ``random_init`` on the
    scenario, then uniform in ``[low_k, high_k]`` per state k (default x_1 ∈ [-1, 1],
    x_2 ∈ [-0.5, 0.5], higher states use the last bound)."""

    values: tuple[tuple[float, ...], ...] = PAPER_INITIAL_STATE
    low: tuple[float, ...] = (-1.0, -0.5)
    high: tuple[float, ...] = (1.0, 0.5)

    def __post_init__(self) -> None:
        if len(self.low) != len(self.high) or not self.low:
            raise ScenarioError("initial_state low and high must be non-empty and of equal length")
        for lo, hi in zip(self.low, self.high):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ScenarioError(f"initial_state bounds ({lo}, {hi}) need finite low <= high")

    def bounds(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        pad = lambda v: np.array([v[min(k, len(v) - 1)] for k in range(m)])  # noqa: E731
        return pad(self.low), pad(self.high)


@dataclass(frozen=True)
class RewardConfig:
    """Per-follower reward, each control step (all terms on TRUE signals; docs/model.md §10):

    ``c_i = error_weight·min(e_i², error_cap²) + effort_weight·(u_i/u_max)²
    + rate_weight·(Δu_i/u_max)²`` with ``e_i = y_i - y_r``, ``r_i = -Δ·c_i``; in the step an
    env diverges each follower also gets ``-(divergence_penalty + Δ·n_left·c_max)``, where
    ``n_left`` is the number of steps the episode had left and ``c_max`` the largest possible
    ``c_i`` (``error_weight·error_cap² + effort_weight + 4·rate_weight``): diverging costs at
    least as much as any policy's rest of the episode, so crashing never pays.
    In ``shared`` mode each follower gets ``(1 - team_weight)·r_i + team_weight·mean_j r_j``.
    """

    error_weight: float = 1.0
    effort_weight: float = 0.01
    rate_weight: float = 0.5
    divergence_penalty: float = 10.0
    team_weight: float = 0.0
    error_cap: float = 5.0

    def __post_init__(self) -> None:
        for name in ("error_weight", "effort_weight", "rate_weight", "divergence_penalty"):
            check_range(f"reward {name}", getattr(self, name), 0.0)
        check_range("reward error_cap", self.error_cap, 0.0, low_open=True)
        check_range("reward team_weight", self.team_weight, 0.0, 1.0)


@dataclass(frozen=True)
class Scenario:
    """Everything a simulation needs; see docs/model.md for the meaning of each part.

    Time: ``control_dt`` Δ (policy step), ``sim_dt`` h (integration step, must divide Δ) and
    ``integrator`` (``rk6``, ``rk4`` or ``euler``: :mod:`mas_envs.core.tableau`); default one
    10 ms step of the sixth-order ``rk6`` per control step, which keeps every §7 metric within
    1e-4 of RK4 at h = 1 ms and one control step within 1e-8 of an adaptive reference
    integration (docs/accuracy.md). ``duration`` T. The paper's own setting is ``control_dt =
    sim_dt = 0.001`` with ``integrator = "rk4"``. Actuator limit ``u_max``; divergence
    threshold ``x_limit``.
    """

    name: str = "custom"
    description: str = ""
    n_agents: int = 4
    control_dt: float = 0.01
    sim_dt: float = 0.01
    duration: float = 20.0
    integrator: str = "rk6"
    u_max: float = 50.0
    x_limit: float = 20.0
    random_init: bool = False
    initial_state: InitialState = field(default_factory=InitialState)
    plant: PlantConfig = field(default_factory=PlantConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    attacks: AttackConfig = field(default_factory=AttackConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        if (
            isinstance(self.n_agents, bool)
            or not isinstance(self.n_agents, int)
            or self.n_agents < 1
        ):
            raise ScenarioError(
                f"n_agents = {self.n_agents!r} is not allowed; allowed: integer >= 1"
            )
        if self.n_agents > MAX_AGENTS:
            raise ScenarioError(
                f"n_agents = {self.n_agents} is not allowed; allowed: 1..{MAX_AGENTS}"
            )
        check_range("control_dt", self.control_dt, 0.0, low_open=True)
        check_range("sim_dt", self.sim_dt, 0.0, low_open=True)
        check_range("duration", self.duration, 0.0, low_open=True)
        ratio = self.control_dt / self.sim_dt
        if not ratio <= MAX_SUBSTEPS:
            raise ScenarioError(
                f"control_dt / sim_dt = {ratio:.3g} substeps per control step is not allowed; "
                f"allowed: at most {MAX_SUBSTEPS}"
            )
        if not self.duration / self.control_dt <= MAX_STEPS:
            raise ScenarioError(
                f"duration / control_dt = {self.duration / self.control_dt:.3g} control steps is "
                f"not allowed; allowed: at most {MAX_STEPS:.0e}"
            )
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ScenarioError(
                f"sim_dt = {self.sim_dt} does not divide control_dt = {self.control_dt}; allowed: "
                "control_dt = k·sim_dt for an integer k >= 1 (a control_dt below the default "
                "sim_dt needs sim_dt set too, e.g. the paper's setting control_dt = sim_dt = "
                "0.001 with integrator = 'rk4': the default rk6 needs only one step per control "
                "step)"
            )
        steps = self.duration / self.control_dt
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise ScenarioError(
                f"control_dt = {self.control_dt} does not divide duration = {self.duration}"
            )
        check_choice("integrator", self.integrator, INTEGRATORS)
        # actions are u/u_max in float32: beyond 1e6 a controller's command (|u| ≲ 1e2) would
        # round to a tiny normalised action or underflow to 0, and the control silently vanish
        check_range("u_max", self.u_max, 0.0, 1e6, low_open=True)
        check_range("x_limit", self.x_limit, 0.0, low_open=True)
        self._check_counts()

    def _check_counts(self) -> None:
        n, m = self.n_agents, self.plant.order
        if not self.random_init:
            vals = self.initial_state.values
            if len(vals) != n:
                raise ScenarioError(
                    f"initial_state.values has {len(vals)} rows but n_agents = {n}; give one "
                    "row per follower or set random_init: true"
                )
            for i, row in enumerate(vals):
                if len(row) != m:
                    raise ScenarioError(
                        f"initial_state.values[{i}] has {len(row)} entries but plant.order = {m}"
                    )
                if any(abs(v) > self.x_limit for v in row):
                    raise ScenarioError(f"initial_state.values[{i}] = {row} exceeds x_limit")
        self.graph.check(n, self.duration)  # spanning trees, shapes (every graph in force)
        for comp in (
            *self.faults.gain,
            *self.faults.bias,
            *self.attacks.sensor,
            *self.attacks.channel,
        ):
            comp.applies_to(n)
            for k in getattr(comp, "states", ()):
                if k > m:
                    raise ScenarioError(f"{comp.kind} states contains {k}; allowed: 1..{m}")
        for d in self.attacks.dos.links if self.attacks.dos else ():
            if d[0] > n or d[1] > n:
                raise ScenarioError(f"dos link {d} names a follower > n_agents = {n}")
        for h in self.plant.heterogeneous:
            if h.agent > n:
                raise ScenarioError(f"plant.heterogeneous agent = {h.agent} exceeds n_agents = {n}")
        for dist in self.plant.disturbances:
            for a in dist.agents:
                if a > n:
                    raise ScenarioError(f"disturbance agents contains {a}; allowed: 1..{n}")

    # ------------------------------------------------------------------ derived
    @property
    def order(self) -> int:
        return self.plant.order

    @property
    def substeps(self) -> int:
        return int(round(self.control_dt / self.sim_dt))

    @property
    def max_steps(self) -> int:
        return int(round(self.duration / self.control_dt))

    @property
    def observation_layout(self) -> dict[str, slice]:
        """Per-follower observation layout (name -> slice), without building a simulator."""
        return observation_layout(
            self.n_agents, self.order, self.graph.mode, self.graph.observation
        )

    @property
    def obs_dim(self) -> int:
        """Length of one follower's observation vector."""
        return observation_size(self.observation_layout)

    @property
    def agents(self) -> list[str]:
        return [f"follower_{i}" for i in range(1, self.n_agents + 1)]

    # ------------------------------------------------------------------ (de)serialisation
    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        return from_data(cls, data)

    def to_dict(self) -> dict[str, Any]:
        return to_data(self)

    @classmethod
    def from_yaml(cls, path_or_text: str | Path) -> Scenario:

        if _is_path(path_or_text):
            data = read_yaml(path_or_text)
        else:
            data = parse_yaml(str(path_or_text), "scenario text")
        if not isinstance(data, dict):
            raise ScenarioError(f"a scenario YAML must hold a mapping, got {type(data).__name__}")
        return cls.from_dict(data)

    def to_yaml(self, path: str | Path | None = None) -> str:
        import yaml

        text = yaml.safe_dump(self.to_dict(), sort_keys=False)
        if path is not None:
            Path(path).write_text(text)
        return text

    def replace(self, **overrides: Any) -> Scenario:
        """A copy with top-level or dotted (``"faults.gain"``) overrides, validated."""
        data = to_data(self, full=True)  # every field, also those to_dict leaves out
        for key, value in overrides.items():
            try:
                merge_override(data, key.replace("__", "."), value)
            except UnknownFieldError as exc:
                # a keyword argument that names no field: say it as Python would (clients such
                # as TorchRL's GymEnv recognise the phrase and drop the keyword)
                raise UnknownFieldError(f"unexpected keyword argument '{key}': {exc}") from None
        return Scenario.from_dict(data)


def _is_path(p: str | Path) -> bool:
    if isinstance(p, Path):
        return True
    return "\n" not in p and p.endswith((".yaml", ".yml"))


_INDEXED = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*)\[(?P<index>-?\d+)\]$")


def merge_override(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data[a][b]... = value`` for ``dotted = "a.b..."``, merging mappings. A part may
    index a list: ``"faults.gain[0].value"``, ``"attacks.channel[1].gain"``. Unknown fields get
    a "did you mean"; an index past a list's end names the list's length."""
    holder, key = locate(data, dotted)
    if isinstance(value, dict) and isinstance(holder[key], dict):
        for k, v in value.items():
            merge_override(holder[key], k, v)
    else:
        holder[key] = to_data(value)


def read_override(data: dict[str, Any], dotted: str) -> Any:
    """The value at ``dotted`` in a scenario's data (same paths and errors as
    :func:`merge_override`)."""
    holder, key = locate(data, dotted)
    return holder[key]


def locate(data: dict[str, Any], dotted: str) -> tuple[Any, Any]:
    """``(holder, key)`` with ``holder[key]`` the field that ``dotted`` names."""
    parts = dotted.split(".")
    node: Any = data
    path: list[str] = []
    for depth, part in enumerate(parts):
        m = _INDEXED.match(part)
        name = m["name"] if m else part
        where = ".".join(path) or "scenario"
        if not isinstance(node, dict) or name not in node:
            raise unknown_key_error(where, name, list(node) if isinstance(node, dict) else [])
        if m:
            seq = node[name]
            if not isinstance(seq, list):
                raise UnknownFieldError(
                    f"{where}.{name} is not a list; it cannot take [{m['index']}]"
                )
            i = int(m["index"])
            if not -len(seq) <= i < len(seq):
                raise ScenarioError(
                    f"{where}.{name}[{i}] is out of range: {where}.{name} has {len(seq)} "
                    f"element{'s' if len(seq) != 1 else ''}"
                )
            holder, key = seq, i
        else:
            holder, key = node, name
        path.append(part)
        if depth == len(parts) - 1:
            return holder, key
        node = holder[key]
