"""Dict <-> frozen-dataclass conversion with validation that names the field.

Every scenario component is a frozen dataclass. ``from_data`` builds one from a plain
mapping (as read from YAML), rejecting unknown keys with a "did you mean" hint, and
``to_data`` turns it back into plain Python types so that a round trip is exact.
Polymorphic lists (faults, attacks, plant terms) carry a ``kind`` key that selects the
class from a registry.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import operator
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value is invalid — of a scenario, controller gains or a training
    config; the message names the field, the value and what is allowed."""


class ConfigTypeError(ConfigError, TypeError):
    """A configuration value has the wrong type (a config error, and a ``TypeError``)."""


class ScenarioError(ConfigError):
    """A scenario value is invalid."""


class ScenarioTypeError(ScenarioError, ConfigTypeError):
    """A scenario value has the wrong type."""


class GainsError(ConfigError):
    """A controller gain is invalid."""


class GainsTypeError(GainsError, ConfigTypeError):
    """A controller gain has the wrong type."""


class TrainConfigError(ConfigError):
    """A training-config value is invalid."""


class TrainConfigTypeError(TrainConfigError, ConfigTypeError):
    """A training-config value has the wrong type."""


#: the type-error class of each config error (a wrong type is both)
TYPE_ERRORS: dict[type[ConfigError], type[ConfigError]] = {
    ConfigError: ConfigTypeError,
    ScenarioError: ScenarioTypeError,
    GainsError: GainsTypeError,
    TrainConfigError: TrainConfigTypeError,
}


def error_of(cls: type) -> type[ConfigError]:
    """The error a bad value of the config dataclass ``cls`` raises (its ``config_error``
    class attribute; scenario components default to :class:`ScenarioError`)."""
    return getattr(cls, "config_error", ScenarioError)


def _yaml_problem(exc: Exception) -> str:
    """One line for a YAML parse error: where, and what."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return f"{where}{problem}"


def _loader() -> type:
    """PyYAML's safe loader, reading ``1e-3`` as a number (YAML 1.2, and what every engineer
    writes) where YAML 1.1 wants ``1.0e-3``."""
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    number = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")
    Loader.add_implicit_resolver("tag:yaml.org,2002:float", number, list("-+0123456789"))
    return Loader


def parse_yaml(text: str, where: str, error: type[ConfigError] = ScenarioError) -> Any:
    """``text`` read as YAML (safe loader), or ``error`` naming ``where``."""
    import yaml

    try:
        return yaml.load(text, Loader=_loader())  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise error(f"{where} is not valid YAML ({_yaml_problem(exc)})") from None


def read_yaml(path: Any, what: str = "scenario file",
              error: type[ConfigError] = ScenarioError) -> Any:  # fmt: skip
    """The YAML content of the file ``path``, or ``error`` saying in one line
    why not (missing, a folder, unreadable, not text, not YAML)."""
    from pathlib import Path

    p = Path(path)
    if not p.exists():
        raise error(f"{what} {path} does not exist")
    if p.is_dir():
        raise error(f"{what} {path} is a folder, not a YAML file")
    try:
        text = p.read_text()
    except UnicodeDecodeError:
        raise error(f"{what} {path} is not a text file") from None
    except OSError as exc:
        raise error(f"{what} {path} cannot be read ({exc.strerror})") from None
    return parse_yaml(text, f"{what} {path}", error)


def did_you_mean(word: str, options: Sequence[str]) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest option, or ``""``."""
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


class UnknownFieldError(ScenarioError, TypeError):
    """A key that names no field. Also a ``TypeError``, as Python raises for an unexpected
    keyword argument — which is what an unknown ``make_scenario(**overrides)`` /
    ``gymnasium.make(..., key=...)`` keyword is (TorchRL's ``GymEnv`` relies on it to drop
    keywords like ``frameskip`` an env does not take)."""


def unknown_key_error(where: str, key: str, allowed: Sequence[str],
                      error: type[ConfigError] = ScenarioError) -> ConfigError:  # fmt: skip
    cls = UnknownFieldError if error is ScenarioError else TYPE_ERRORS[error]
    return cls(
        f"unknown {where} field '{key}'{did_you_mean(key, allowed)} "
        f"(allowed: {', '.join(sorted(allowed))})"
    )


# --------------------------------------------------------------------------- checks
def check_integer(name: str, value: object, minimum: int, meaning: str = "",
                  error: type[Exception] = ConfigError) -> int:  # fmt: skip
    """``value`` as an int ``>= minimum`` (not a bool), or ``error`` saying what is allowed
    (``meaning`` in parentheses, e.g. ``"seeds 0..K-1"``): every count and seed argument."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        note = f" ({meaning})" if meaning else ""
        raise error(f"{name} = {value!r} is not allowed; allowed: an integer >= {minimum}{note}")
    return value


def check_decision_interval(value: object, name: str = "decision_interval",
                            error: type[ConfigError] = ScenarioError) -> int:  # fmt: skip
    """``value`` as an int ``k >= 1`` (control steps per decision), or ``error``."""
    allowed = "allowed: an integer >= 1 (control steps per decision)"
    try:
        k = operator.index(value)  # ints and numpy integers; not floats, bools are refused below
    except TypeError:
        k = None
    if k is None or isinstance(value, bool) or k < 1:
        raise error(f"{name} = {value!r} is not allowed; {allowed}")
    return k


def check_action_limit(value: object, name: str = "action_limit",
                       error: type[ConfigError] = ScenarioError) -> float:  # fmt: skip
    """``value`` as a float in (0, 1] (the views' action bound, a fraction of ``u_max``), or
    ``error``."""
    allowed = "allowed: a number in (0, 1] (the largest |action|, as a fraction of u_max)"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{name} = {value!r} is not allowed; {allowed}")
    if not (math.isfinite(float(value)) and 0.0 < float(value) <= 1.0):
        raise error(f"{name} = {value!r} is not allowed; {allowed}")
    return float(value)


def _require_number(name: str, value: object, error: type[ConfigError]) -> None:
    """Raise ``error``'s type-error class unless ``value`` is an int or float (not a bool)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise TYPE_ERRORS.get(error, error)(
            f"{name} must be a number, got {value!r} ({type(value).__name__})"
        )


def check_finite(name: str, value: float, error: type[ConfigError] = ScenarioError) -> None:
    _require_number(name, value, error)
    if not math.isfinite(value):
        raise error(f"{name} = {value!r} is not allowed: it must be finite")


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
    error: type[ConfigError] = ScenarioError,
) -> None:
    """Raise ``error`` unless ``low <= value <= high`` (or open bounds)."""
    _require_number(name, value, error)
    if math.isnan(value) or (not allow_inf and math.isinf(value)):
        raise error(f"{name} = {value!r} is not allowed: it must be finite")
    bad_low = value <= low if low_open else value < low
    bad_high = value >= high if high_open else value > high
    if bad_low or bad_high:
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        raise error(f"{name} = {value!r} is out of range; allowed: {lb}{low}, {high}{hb}")


def check_choice(name: str, value: Any, allowed: Sequence[str],
                 error: type[ConfigError] = ScenarioError) -> None:  # fmt: skip
    if value not in allowed:
        hint = did_you_mean(str(value), allowed) if isinstance(value, str) else ""
        raise error(
            f"{name} = {value!r} is not allowed{hint}; allowed: {', '.join(map(repr, allowed))}"
        )


# --------------------------------------------------------------------------- conversion
_REGISTRIES: dict[type, dict[str, type]] = {}


def register(base: type, kind: str):
    """Class decorator: register ``cls`` under ``kind`` for the polymorphic ``base``."""

    def deco(cls: type) -> type:
        _REGISTRIES.setdefault(base, {})[kind] = cls
        cls.kind = kind  # type: ignore[attr-defined]
        return cls

    return deco


def registry(base: type) -> dict[str, type]:
    return _REGISTRIES.setdefault(base, {})


def _convert(tp: Any, value: Any, path: str, error: type[ConfigError] = ScenarioError) -> Any:
    type_error = TYPE_ERRORS[error]
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        errors = []
        for a in non_none:
            try:
                return _convert(a, value, path, error)
            except (TypeError, ValueError) as exc:
                errors.append(exc)
        # the error of an alternative of the value's shape (a list's, a mapping's) says what
        # is wrong inside it; when none has that shape, say which shapes are allowed
        shapes = [_shape(a) for a in non_none]
        fitting = [e for e, k in zip(errors, shapes) if k is None or k == _shape_of(value)]
        if fitting:
            raise fitting[-1]
        if len(set(shapes)) > 1:
            raise type_error(f"{path} must be a {' or a '.join(dict.fromkeys(shapes))}, "
                             f"got {value!r}")  # fmt: skip
        raise errors[-1]
    if origin is typing.Literal:
        check_choice(path, value, args, error)
        return value
    if origin is dict:
        if not isinstance(value, Mapping):
            raise type_error(f"{path} must be a mapping, got {value!r}")
        kt, vt = args
        return {
            _convert(kt, k, path, error): _convert(vt, v, f"{path}.{k}", error)
            for k, v in value.items()
        }
    if origin is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise type_error(f"{path} must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]", error) for i, v in enumerate(value))
        if len(value) != len(args):
            raise error(f"{path} must have {len(args)} entries, got {len(value)}")
        return tuple(
            _convert(a, v, f"{path}[{i}]", error) for i, (a, v) in enumerate(zip(args, value))
        )
    if isinstance(tp, type) and tp in _REGISTRIES:
        return build_kind(tp, value, path)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        return from_data(tp, value, path)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            if isinstance(value, str) and value.strip().lower().lstrip("+-") in ("inf", "infinity"):
                return float(value)  # YAML writes ".inf" but users write "inf"
            hint = " (a string: write the number without quotes)" if isinstance(value, str) else ""
            raise type_error(f"{path} must be a number, got {value!r}{hint}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise type_error(f"{path} must be an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise type_error(f"{path} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise type_error(f"{path} must be a string, got {value!r}")
        return value
    return value


def _shape(tp: Any) -> str | None:
    """``"list"`` or ``"mapping"``: the shape of value the type ``tp`` takes (None: a scalar)."""
    if typing.get_origin(tp) is tuple:
        return "list"
    if typing.get_origin(tp) is dict or dataclasses.is_dataclass(tp) or tp in _REGISTRIES:
        return "mapping"
    return None


def _shape_of(value: Any) -> str | None:
    if isinstance(value, Mapping):
        return "mapping"
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        return "list"
    return None


def build_kind(base: type, value: Any, path: str) -> Any:
    """Build a registered subclass of ``base`` from ``{"kind": name, ...}``."""
    if isinstance(value, base):
        return value
    if not isinstance(value, Mapping):
        raise ScenarioTypeError(f"{path} must be a mapping with a 'kind' key, got {value!r}")
    kinds = registry(base)
    if "kind" not in value:
        raise ScenarioError(f"{path} needs a 'kind'; allowed: {', '.join(sorted(kinds))}")
    kind = value["kind"]
    if kind not in kinds:
        raise ScenarioError(
            f"{path}.kind = {kind!r} is unknown{did_you_mean(str(kind), list(kinds))}; "
            f"allowed: {', '.join(sorted(kinds))}"
        )
    rest = {k: v for k, v in value.items() if k != "kind"}
    return from_data(kinds[kind], rest, path)


def from_data(cls: type[T], data: Mapping[str, Any] | None, path: str = "") -> T:
    """Build the dataclass ``cls`` from ``data``, validating every key; a bad value raises
    :func:`error_of` ``(cls)``."""
    error = error_of(cls)
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise TYPE_ERRORS[error](f"{path or cls.__name__} must be a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs = {}
    for key, value in data.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in fields:
            label = path or cls.__name__
            raise unknown_key_error(f"{label}", str(key), list(fields), error)
        kwargs[key] = _convert(hints[key], value, where, error)
    try:
        return cls(**kwargs)
    except error as exc:
        if path and not str(exc).startswith(path):
            raise error(f"{path}: {exc}") from None
        raise


def to_data(obj: Any, full: bool = False) -> Any:
    """Plain-Python (YAML-safe) form of a scenario component; inverse of ``from_data``.

    A component with a ``data_omits()`` method leaves out the fields it names (optional fields
    at their defaults, so the data of a component that does not use them stays as it is);
    ``full`` keeps every field (the data an override is merged into)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {}
        if hasattr(type(obj), "kind") and any(
            type(obj) in r.values() for r in _REGISTRIES.values()
        ):
            out["kind"] = type(obj).kind
        omit = () if full or not hasattr(obj, "data_omits") else obj.data_omits()
        for f in dataclasses.fields(obj):
            if f.init and f.name not in omit:
                out[f.name] = to_data(getattr(obj, f.name), full)
        return out
    if isinstance(obj, tuple):
        return [to_data(v, full) for v in obj]
    if isinstance(obj, dict):
        return {k: to_data(v, full) for k, v in obj.items()}
    if isinstance(obj, float) and math.isinf(obj):
        return obj
    return obj
