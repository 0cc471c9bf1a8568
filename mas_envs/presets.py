"""Named scenario presets (docs/model.md §8). ``make_scenario(name, **overrides)`` builds one."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mas_envs.config.validation import ScenarioError, did_you_mean, read_yaml
from mas_envs.core.attacks import (
    AttackConfig,
    ChannelGain,
    MultiplicativeDeception,
    RandomDirection,
    SignSwitch,
)
from mas_envs.core.dos import DoSAttack
from mas_envs.core.faults import (
    ConstantBias,
    FaultConfig,
    LossOfEffectiveness,
    SinusoidalBias,
    SinusoidalGain,
)
from mas_envs.core.graph import EpisodeGraphs, GraphConfig, TopologyChoice
from mas_envs.scenario import Scenario

#: paper §5 faults: ρ_i = 1 + 0.3 sin(x_i1 + i t), ζ_i = 0.15 cos(1.5 t), from t = 0
PAPER_FAULTS = FaultConfig(gain=(SinusoidalGain(),), bias=(SinusoidalBias(),))
#: paper §5 deception: Γ_i(t) = 0.1 sin(t) cos(2t) on 10 <= t <= 18, all followers
PAPER_DECEPTION = MultiplicativeDeception(amplitude=0.1, w1=1.0, w2=2.0, onset=10.0, end=18.0)


def _paper_nominal() -> Scenario:
    return Scenario(
        name="paper-nominal",
        description="Paper example (eq. 5.1), no faults, no attacks (paper Figs. 5, 12, 14, 16).",
    )


def _paper_fault_attack() -> Scenario:
    return Scenario(
        name="paper-fault-attack",
        description=(
            "Paper example with the §5 actuator faults from t = 0 and sensor deception on "
            "10-18 s (paper Figs. 6-9, 13, 15, 17, Table 2)."
        ),
        faults=PAPER_FAULTS,
        attacks=AttackConfig(sensor=(PAPER_DECEPTION,)),
    )


def _severe_fault() -> Scenario:
    return Scenario(
        name="severe-fault",
        description=(
            "Abrupt loss of effectiveness ρ 1 -> 0.4 at t = 5 s on followers 1 and 3, a bias "
            "step of 0.5 at t = 8 s on every follower, deception amplitude 0.3 on 10-18 s."
        ),
        faults=FaultConfig(
            gain=(LossOfEffectiveness(value=0.4, onset=5.0, agents=(1, 3)),),
            bias=(ConstantBias(value=0.5, onset=8.0),),
        ),
        attacks=AttackConfig(
            sensor=(MultiplicativeDeception(amplitude=0.3, onset=10.0, end=18.0),)
        ),
    )


def _reversed_direction() -> Scenario:
    return Scenario(
        name="reversed-direction",
        description="Control channel d = -1 for the whole episode (unknown control direction), "
        "plus the paper's faults.",
        faults=PAPER_FAULTS,
        attacks=AttackConfig(channel=(ChannelGain(gain=-1.0),)),
    )


def _direction_switch() -> Scenario:
    return Scenario(
        name="direction-switch",
        description="Control direction switches d: 1 -> -1 at t = 10 s (outside the paper's "
        "assumptions), plus the paper's faults.",
        faults=PAPER_FAULTS,
        attacks=AttackConfig(channel=(SignSwitch(onset=10.0, before=1.0, after=-1.0),)),
    )


def _dos() -> Scenario:
    return Scenario(
        name="dos",
        description="Graph mode (ring, leader pinned to follower 1), DoS on every link with a "
        "30 % duty cycle (mean attack 0.3 s), plus the paper's faults.",
        graph=GraphConfig(mode="graph"),
        faults=PAPER_FAULTS,
        attacks=AttackConfig(dos=DoSAttack(duty_cycle=0.3, mean_duration=0.3)),
    )


def _randomized() -> Scenario:
    return Scenario(
        name="randomized",
        description=(
            "For RL training: random initial states; per episode and follower, sinusoidal "
            "gain fault base ∈ [0.5, 1.2], amplitude ∈ [0, 0.4], bias amplitude ∈ [0, 0.4], "
            "bias offset ∈ [-0.3, 0.3], deception amplitude ∈ [0, 0.3] on 10-18 s."
        ),
        random_init=True,
        faults=FaultConfig(
            gain=(SinusoidalGain(randomize={"base": (0.5, 1.2), "amplitude": (0.0, 0.4)}),),
            bias=(SinusoidalBias(randomize={"amplitude": (0.0, 0.4), "offset": (-0.3, 0.3)}),),
        ),
        attacks=AttackConfig(
            sensor=(
                MultiplicativeDeception(
                    amplitude=0.1, onset=10.0, end=18.0, randomize={"amplitude": (0.0, 0.3)}
                ),
            )
        ),
    )


def _randomized_direction() -> Scenario:
    base = _randomized()
    return Scenario(
        name="randomized-direction",
        description=(
            "For training direction-aware policies: `randomized`, plus a control direction "
            "d_i = ±1 drawn per episode and follower (reversed with probability 0.5) that flips "
            "sign once, with probability 0.5, at a time drawn in [5, 15] s."
        ),
        random_init=True,
        faults=base.faults,
        attacks=AttackConfig(sensor=base.attacks.sensor, channel=(RandomDirection(),)),
    )


#: the topologies ``randomized-graph`` draws from, one per episode (docs/model.md §8)
RANDOM_GRAPHS = EpisodeGraphs(
    topologies=(
        TopologyChoice("ring"),
        TopologyChoice("random-regular", degree=2),
        TopologyChoice("erdos-renyi", p=0.5),
    ),
    pinned=(1, 3),
)


def _randomized_graph() -> Scenario:
    base = _randomized()
    return Scenario(
        name="randomized-graph",
        description=(
            "For RL training in graph mode: `randomized` over 8 followers, with per episode a "
            "graph drawn from the env's seed: a ring, a random 2-regular graph or an "
            "Erdős-Rényi graph with p = 0.5, 1-3 pinned followers, the followers relabelled at "
            "random (N is fixed: the observation size depends on it)."
        ),
        n_agents=8,
        random_init=True,
        graph=GraphConfig(mode="graph", randomize=RANDOM_GRAPHS),
        faults=base.faults,
        attacks=base.attacks,
    )


PRESETS: dict[str, Callable[[], Scenario]] = {
    "paper-nominal": _paper_nominal,
    "paper-fault-attack": _paper_fault_attack,
    "severe-fault": _severe_fault,
    "reversed-direction": _reversed_direction,
    "direction-switch": _direction_switch,
    "dos": _dos,
    "randomized": _randomized,
    "randomized-direction": _randomized_direction,
    "randomized-graph": _randomized_graph,
}


def list_scenarios() -> list[str]:
    """Names of the presets, in docs/model.md §8 order."""
    return list(PRESETS)


#: the scenario files being read, innermost last (a ``base:`` chain; a repeat is a cycle)
_READING: list[str] = []


def _from_yaml(path: str) -> Scenario:
    """A full scenario, or ``{base: PRESET, overrides: {PATH: VALUE, ...}}`` — a preset with
    (dotted, list-indexed) overrides, e.g. ``faults.gain[0].value: 0.4``. A ``base:`` that
    is a relative ``.yaml`` path is read from the folder of the file that names it (not the
    working directory). A ``base:`` chain that comes back to a file already being read is
    refused (it names the cycle)."""
    import os

    real = os.path.realpath(path)
    if real in _READING:
        chain = [os.path.basename(p) for p in _READING[_READING.index(real) :]] + [path]
        raise ScenarioError(
            f"scenario file {path}: its base: chain is a cycle ({' -> '.join(chain)})"
        )
    data = read_yaml(path)
    if isinstance(data, dict) and "base" in data:
        extra = set(data) - {"base", "overrides"}
        if extra:
            raise ScenarioError(f"{path}: a 'base' scenario file takes only 'base' and "
                                f"'overrides', not {sorted(extra)}")  # fmt: skip
        overrides = data.get("overrides") or {}
        if not isinstance(overrides, dict):
            raise ScenarioError(f"{path}: 'overrides' must be a mapping of PATH: VALUE")
        if not isinstance(data["base"], str):
            raise ScenarioError(f"{path}: 'base' must be a preset name or a .yaml file")
        base_name = data["base"]
        if base_name.endswith((".yaml", ".yml")) and not os.path.isabs(base_name):
            base_name = os.path.join(os.path.dirname(path), base_name)
        _READING.append(real)
        try:
            base = make_scenario(base_name)
        finally:
            _READING.pop()
        return base.replace(**overrides)  # overrides may rename it
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario file {path} must hold a mapping, got {type(data).__name__}")
    return Scenario.from_dict(data)


def make_scenario(name: str | Scenario = "paper-fault-attack", **overrides: Any) -> Scenario:
    """Preset ``name`` with ``overrides`` (top-level fields, or dotted / ``__`` paths such as
    ``faults__gain=[...]``, ``**{"reference.freq": 1.0}`` or list elements
    ``**{"faults.gain[0].value": 0.4}``), validated.

    ``name`` may also be a path to a YAML file or an existing :class:`Scenario`.
    """
    if isinstance(name, Scenario):
        base = name
    elif isinstance(name, str) and name.endswith((".yaml", ".yml")):
        base = _from_yaml(name)
    elif name in PRESETS:
        base = PRESETS[name]()
    else:
        raise ScenarioError(
            f"unknown scenario {name!r}{did_you_mean(str(name), list(PRESETS))}; "
            f"allowed: {', '.join(PRESETS)} or a .yaml file"
        )
    return base.replace(**overrides) if overrides else base
