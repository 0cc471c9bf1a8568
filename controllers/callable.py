"""Any Python callable as a policy (no torch): :class:`CallablePolicy` and
:func:`load_callable` (``--policy package.module:function``), beside the analytic controllers
so that evaluating one never imports the training layer."""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

import numpy as np

from controllers.base import Policy, PolicyOutputError


class CallablePolicy(Policy):
    """Any Python callable as a policy, on the same metrics as the analytic controllers.

    ``fn(obs) -> actions`` with ``obs`` ``(E, N, D)`` float32 (every env, every follower;
    layout ``env.observation_layout``) and actions ``(E, N)`` normalised to [-1, 1]. A callable
    with ``per_agent = True`` is called per follower instead: ``fn(obs_i (E, D)) -> (E,)``.
    Optional attributes: ``reset(mask)`` (called with the envs whose episode starts),
    ``decision_interval`` (control steps per decision, default 1). On the command line:
    ``mas-envs compare --policy package.module:function``. A wrong shape, NaN/inf or an
    action outside [-1, 1] raises ``ValueError`` naming the follower, env and step.
    """

    def __init__(self, fn: Any, name: str, scenario: Any = None):
        self.fn = fn
        self.name = name
        self.decision_interval = int(getattr(fn, "decision_interval", 1))
        self._calls = 0
        if scenario is not None:
            super().__init__(scenario.observation_layout, scenario, 1)

    def bind(self, env: Any) -> CallablePolicy:
        target = getattr(env, "unwrapped", env)
        layout = getattr(target, "observation_layout", None) or getattr(target, "layout", None)
        Policy.__init__(self, layout, target.scenario, getattr(target, "n_envs", 1))
        return self

    def _reset_state(self, mask: np.ndarray) -> None:
        self._calls = 0 if mask.all() else self._calls
        if hasattr(self.fn, "reset"):
            self.fn.reset(mask)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        E, N = obs.shape[:2]
        obs32 = np.asarray(obs, np.float32)
        if getattr(self.fn, "per_agent", False):
            cols = [np.asarray(self.fn(obs32[:, i]), float).reshape(-1) for i in range(N)]
            if any(c.shape != (E,) for c in cols):
                bad = next(i for i, c in enumerate(cols) if c.shape != (E,))
                raise PolicyOutputError(
                    f"policy {self.name} returned shape {cols[bad].shape} for follower_{bad + 1} "
                    f"at step {self._calls}; expected ({E},)"
                )
            a = np.stack(cols, axis=1)
        else:
            a = np.asarray(self.fn(obs32), float)
            if a.shape != (E, N):
                raise PolicyOutputError(
                    f"policy {self.name} returned shape {a.shape} at step {self._calls}; "
                    f"expected (E, N) = ({E}, {N})"
                )
        bad = ~np.isfinite(a) | (np.abs(a) > 1.0)
        if bad.any():
            e, i = map(int, np.argwhere(bad)[0])
            what = "NaN/inf" if not np.isfinite(a[e, i]) else f"{a[e, i]:g} (outside [-1, 1])"
            raise PolicyOutputError(
                f"policy {self.name} returned {what} for follower_{i + 1} of env {e} at decision "
                f"{self._calls}; actions must be finite and in [-1, 1]"
            )
        self._calls += 1
        return a


def load_callable(spec: str, scenario: Any = None) -> CallablePolicy:
    """``"package.module:function"`` (or ``:attribute`` of an object) as a :class:`CallablePolicy`."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"policy {spec!r} is not of the form package.module:function")
    if os.getcwd() not in sys.path:  # as `python -m` and uvicorn: a module beside you imports
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"policy {spec}: cannot import module {module_name!r} ({exc})") from exc
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"policy {spec}: module {module_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"policy {spec}: {attr!r} is not callable")
    return CallablePolicy(obj, name=spec, scenario=scenario)
