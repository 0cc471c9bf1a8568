"""The external channels of a batched core (:data:`~mas_envs.core.families.EXTERNAL`): the
sensor deception Γ_i, the control-channel injection Ω_i and the jam of a follower's incoming
links, set by the caller for each control step (an attacker's action) on top of the
scenario's own faults and attacks.

Γ_i and Ω_i are one extra row per follower of their family, after the scenario's rows; the
caller's value goes into the row's driven field, where the family's own formula returns it
exactly (so a scripted waveform fed through the channel step by step gives the scripted
trajectory bit for bit). The jam is the network's mask (:attr:`Network.jam
<mas_envs.core.network.Network.jam>`): a jammed follower receives nothing and holds the last
values it received, as under DoS.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mas_envs.core.families import EXTERNAL, FAMILIES


class ExternalChannels:
    """The channels ``names`` of ``core``, added to its rows on construction."""

    def __init__(self, core: Any, names: Sequence[str]):
        names = tuple(dict.fromkeys(names))
        bad = [n for n in names if n not in EXTERNAL]
        if bad:
            raise ValueError(f"unknown external channel {bad[0]!r}; allowed: "
                             f"{', '.join(EXTERNAL)}")  # fmt: skip
        self.core, self.names, self.slot = core, names, {}
        for name in names:
            ch = EXTERNAL[name]
            if ch.family is None:
                core.network.jam = np.zeros((core.n_envs, core.n_agents), bool)
                continue
            rows = getattr(core, ch.family)
            self.slot[name] = rows.shape[2]
            extra = np.broadcast_to(ch.row(), rows.shape[:2] + (1, rows.shape[3]))
            setattr(core, ch.family, np.concatenate([rows, extra], axis=2))
            core._has_sensor |= ch.family == "sensor"

    def set(self, **values) -> None:
        """Drive the external channels for the next control step: ``sensor`` Γ_i,
        ``injection`` Ω_i, ``jam`` (> 0: jammed), each ``(E, N)`` (or broadcastable), finite.
        A channel not given keeps its value; a reset sets a reset env's channels to 0.
        ``ValueError`` (nothing changed) for a channel this core does not drive, a wrong
        shape or a NaN."""
        shape = (self.core.n_envs, self.core.n_agents)
        checked = {}
        for name, v in values.items():
            if name not in self.names:
                raise ValueError(f"external channel {name!r} is not driven by this core "
                                 f"(driven: {', '.join(self.names) or 'none'}; build it with "
                                 f"external=({name!r}, ...))")  # fmt: skip
            a = np.asarray(v, dtype=float)
            try:
                a = np.broadcast_to(a, shape)
            except ValueError:
                raise ValueError(f"external {name}: shape {a.shape} does not fit (n_envs, "
                                 f"n_agents) = {shape}") from None  # fmt: skip
            if not np.isfinite(a).all():
                raise ValueError(f"external {name} holds NaN or inf")
            checked[name] = a
        for name, a in checked.items():
            self.write(name, a, None)

    def clear(self, mask: np.ndarray) -> None:
        """Every channel of the envs in ``mask`` back to 0 (at their reset)."""
        zero = np.zeros((self.core.n_envs, self.core.n_agents))
        for name in self.names:
            self.write(name, zero, mask)

    def write(self, name: str, a: np.ndarray, mask: np.ndarray | None) -> None:
        """Channel ``name`` of the envs in ``mask`` (default all) set to ``a`` ``(E, N)``."""
        core, ch = self.core, EXTERNAL[name]
        sel = slice(None) if mask is None else mask
        if ch.family is None:
            core.network.jam[sel] = a[sel] > 0
            return
        rows, col, k = (
            getattr(core, ch.family),
            FAMILIES[ch.family].index(ch.driven),
            self.slot[name],
        )
        rows[sel, :, k, col] = a[sel]
        if core._kparams is not None and ch.family != "sensor":  # the block kernel's copy
            sl = core._kparams.slots
            getattr(sl, ch.family)[k, col, :] = rows[sl.slot_env, sl.slot_agent, k, col]

    def values(self, name: str) -> np.ndarray:
        """The current ``(E, N)`` values of channel ``name`` (the jam as 0/1)."""
        ch = EXTERNAL[name]
        if ch.family is None:
            return self.core.network.jam.astype(float)
        rows = getattr(self.core, ch.family)
        return rows[:, :, self.slot[name], FAMILIES[ch.family].index(ch.driven)].copy()
