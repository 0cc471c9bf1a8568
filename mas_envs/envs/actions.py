"""Validation of actions at the env boundary (docs/design-choices.md, "Environment interface": a rejected call changes nothing).

A rejected action raises before anything is touched, so the env is exactly as before.
Finite out-of-range actions are clipped to [-limit, limit], the view's ``action_limit``
(docs/model.md §2; documented in the env docstrings).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np


def validate_action_dict(actions: object, agents: Sequence[str], limit: float = 1.0) -> np.ndarray:
    """``{agent: action}`` for exactly the live ``agents`` -> normalised array ``(N,)`` in
    ``[-limit, limit]``."""
    if type(actions) is dict and len(actions) == len(agents):  # the common case, checked fast:
        out = []  # same size + every agent = the same keys; Box samples / policy outputs
        for agent in agents:
            v = actions.get(agent)
            if type(v) is not np.ndarray or v.shape != (1,) or v.dtype.kind != "f":
                break
            x = v.item()
            if not -limit <= x <= limit:  # out of range: clipped; NaN, ±inf: named below
                if not -math.inf < x < math.inf:
                    break
                x = limit if x > 0 else -limit
            out.append(x)
        else:
            return np.array(out)
    if not isinstance(actions, Mapping):
        raise TypeError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
    missing = [a for a in agents if a not in actions]
    unknown = [a for a in actions if a not in agents]
    if unknown:
        raise KeyError(
            f"actions given for unknown or finished agent(s) {unknown}; live agents: {list(agents)}"
        )
    if missing:
        raise KeyError(f"actions missing for agent(s) {missing}; every live agent must act")
    out = np.empty(len(agents))
    for i, agent in enumerate(agents):
        a = actions[agent]
        arr = _numeric(a, f"action of {agent}")
        if arr.size != 1 or arr.ndim > 1:
            raise ValueError(
                f"action of {agent} has shape {arr.shape}; expected (1,) (Box(-1, 1, (1,)))"
            )
        out[i] = arr.reshape(())
    check_finite_actions(out, list(agents))
    return np.clip(out, -limit, limit)


def validate_vector_actions(actions: object, agents: Sequence[str], dim: int) -> np.ndarray:
    """``{agent: action (dim,)}`` for exactly the live ``agents`` -> ``(len(agents), dim)``
    clipped to [-1, 1]; a missing or unknown agent, a wrong shape or NaN/inf raise."""
    if not isinstance(actions, Mapping):
        raise TypeError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
    unknown = [a for a in actions if a not in agents]
    if unknown:
        raise KeyError(
            f"actions given for unknown or finished agent(s) {unknown}; live agents: {list(agents)}"
        )
    missing = [a for a in agents if a not in actions]
    if missing:
        raise KeyError(f"actions missing for agent(s) {missing}; every live agent must act")
    return np.stack([validate_action_array(actions[a], (dim,), f"action of {a}") for a in agents])


def validate_action_array(
    action: object, shape: tuple[int, ...], what: str = "action", limit: float = 1.0
) -> np.ndarray:
    """Array action of exactly ``shape`` (or one that squeezes to it) -> float array, clipped."""
    arr = _numeric(action, what)
    if arr.shape != shape:
        if arr.size == int(np.prod(shape)) and arr.squeeze().shape == tuple(
            s for s in shape if s != 1
        ):
            arr = arr.reshape(shape)
        else:
            raise ValueError(f"{what} has shape {arr.shape}; expected {shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr)).tolist()
        raise ValueError(f"{what} contains NaN or inf at index {bad}; actions must be finite")
    return np.clip(arr, -limit, limit)


def _numeric(value: object, what: str) -> np.ndarray:
    """``value`` as a float array if it is a real number or an array of them (bool, int,
    float); strings, ``None``, complex and object arrays raise ``TypeError``."""
    raw = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if raw is None or raw.dtype.kind not in "biuf":
        kind = type(value).__name__ if raw is None else f"{type(value).__name__} of {raw.dtype}"
        raise TypeError(f"{what} must be numeric (real numbers), got {kind}: {value!r}")
    return raw.astype(float)


def check_finite_actions(values: np.ndarray, names: list[str]) -> None:
    if not np.all(np.isfinite(values)):
        bad = [names[i] for i in np.flatnonzero(~np.isfinite(values))]
        raise ValueError(f"action of {', '.join(bad)} is NaN or inf; actions must be finite")
