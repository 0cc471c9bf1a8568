"""The integration kernel's parameters (:class:`KernelParams`, built by :func:`make_params`
from the core's arrays; the integrators' tableaux are :mod:`mas_envs.core.tableau`), read by the
block kernel (:mod:`mas_envs.core.kernel`, slots innermost, vectorised) at every batch size.

**Slots.** The block kernel's vector axis is the *slot*, one (follower, env) pair. Followers
with the same structure — the same plant term kinds and inputs, the same disturbances and the
same fault and attack slots in use — form a *group*; a group's slots run follower-major
(slot ``i·E + e`` within the group), so a block of slots spans followers as well as envs and a
batch of 32 envs of 4 followers is one vector of 128, not four of 32 (at small batches the
per-pass set-up of a short vector loop cost as much as its arithmetic). Within a group every
term kind and every skip is the same, so a block runs the same code for all its slots; the
follower's own coefficients come per slot.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mas_envs.core.attacks import CHANNEL_GAIN_NEUTRAL, INJECTION_NEUTRAL
from mas_envs.core.fastmath import FAST_RANGE
from mas_envs.core.faults import BIAS_NEUTRAL, GAIN_NEUTRAL
from mas_envs.core.plant import (
    TRIG_CODES,
)
from mas_envs.core.terms import (
    B_FREQ,
    B_PHASE,
    D_AMP,
    D_FREQ,
    D_PHASE,
    G_FREQ,
    G_PHASE,
    G_STATE_COEF,
    J_FREQ,
    J_PHASE,
    J_STATE_COEF,
    P_COEF,
    P_FREQ,
    P_INPUT,
)  # fmt: skip

#: slots per block of the block kernel (a block's scratch arrays stay in L1/L2)
BLOCK = 256


class SlotParams(NamedTuple):
    """What the block kernel reads: the slot layout (module docstring; ``S = N·E`` slots,
    ``G`` groups).

    ``x_scale`` the largest coefficient multiplying a state inside a sin/cos (for the
    fast-range test); ``slot_env``, ``slot_agent`` ``(S,)`` the env and follower of each slot;
    ``blocks`` ``(B, 3)`` = (group, first slot, slots) of each block; per group ``g_codes``,
    ``g_input`` ``(G, m, Q)`` the term kinds and input states, ``g_dist_on`` ``(G, m, Qd)`` and
    ``g_gain_on`` … ``g_inj_on`` ``(G, K)`` the terms and slots in use (:func:`slots_in_use`); per slot ``s_plant`` ``(m, Q, 2, S)`` = (coef, freq), ``s_dist`` ``(m, Qd,
    3, S)`` and the fault and attack rows ``gain`` ``(Kg, 9, S)``, ``bias`` ``(Kb, 6, S)``,
    ``chgain`` ``(Kc, 4, S)``, ``inj`` ``(Ki, 6, S)`` (:mod:`mas_envs.core.faults`,
    :mod:`mas_envs.core.attacks`).
    """

    x_scale: float
    slot_env: np.ndarray
    slot_agent: np.ndarray
    blocks: np.ndarray
    g_codes: np.ndarray
    g_input: np.ndarray
    g_dist_on: np.ndarray
    g_gain_on: np.ndarray
    g_bias_on: np.ndarray
    g_chgain_on: np.ndarray
    g_inj_on: np.ndarray
    s_plant: np.ndarray
    s_dist: np.ndarray
    gain: np.ndarray
    bias: np.ndarray
    chgain: np.ndarray
    inj: np.ndarray


class KernelParams(NamedTuple):
    """Everything the kernel reads besides the state and the inputs, built once per core and
    rebuilt (``BatchedCore._params``, on the next step) after a reset redraws per-env rows:
    the slot layout ``slots`` (handed to the kernel as a plain tuple,
    :func:`mas_envs.core.jit.plain`), and ``time_exact`` True when a time argument
    (``freq·t + phase`` up to the episode's end) can leave the fast sin/cos range, which
    forces libm everywhere."""

    slots: SlotParams
    time_exact: bool


def _slots_on(rows: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """``(N, K)`` True where any env's row ``(E, N, K, W)`` differs from ``neutral``."""
    return np.ascontiguousarray(np.any(rows != neutral, axis=(0, 3)))


def slots_in_use(gain, bias, chgain, inj) -> tuple[np.ndarray, ...]:
    """``(gain_on, bias_on, chgain_on, inj_on)``, each ``(N, K)``: False where a slot holds the
    neutral row in every env (ρ·1, ζ + 0, d·1, Ω + 0: skipping it changes no bit, and saves
    its sin/cos); per-env rows given env first, ``(E, N, K, W)``."""
    return (_slots_on(gain, GAIN_NEUTRAL), _slots_on(bias, BIAS_NEUTRAL),
            _slots_on(chgain, CHANNEL_GAIN_NEUTRAL), _slots_on(inj, INJECTION_NEUTRAL))  # fmt: skip


def groups(codes, terms, dist, on: tuple[np.ndarray, ...]) -> list[list[int]]:
    """The followers grouped by structure (module docstring), in order of their first member:
    the same term kinds and inputs, the same disturbances in use and the same fault and attack
    slots in use (``on``: the ``(N, K)`` flags of :func:`slots_in_use`)."""
    keys: dict[bytes, list[int]] = {}
    for i in range(codes.shape[0]):
        key = b"".join(np.ascontiguousarray(a).tobytes() for a in
                       (codes[i], terms[i, ..., P_INPUT], dist[i, ..., D_AMP] != 0.0,
                        *(flags[i] for flags in on)))  # fmt: skip
        keys.setdefault(key, []).append(i)
    return list(keys.values())


def _slot_rows(rows: np.ndarray, members: list[list[int]]) -> np.ndarray:
    """``(E, N, K, W)`` per-env rows as ``(K, W, S)``: group after group, within a group
    follower-major (slot ``i·E + e``)."""
    order = [i for g in members for i in g]
    picked = rows if order == list(range(rows.shape[1])) else rows[:, order]
    k, w = rows.shape[2], rows.shape[3]
    return np.ascontiguousarray(picked.transpose(2, 3, 1, 0)).reshape(k, w, -1)


def slot_layout(codes, terms, dist, on, members, n_env: int, block: int) -> dict[str, np.ndarray]:
    """The slot layout's index arrays and per-group / per-slot tables (:class:`SlotParams`)
    for the follower groups ``members`` (:func:`groups`); it changes only with the groups and
    the batch size, so :func:`make_params` reuses it (``layouts``)."""
    agent = np.repeat(np.array([i for g in members for i in g], np.int64), n_env)
    blocks, first = [], 0
    for gi, g in enumerate(members):
        end = first + len(g) * n_env
        blocks += [(gi, b0, min(block, end - b0)) for b0 in range(first, end, block)]
        first = end
    lead = [g[0] for g in members]  # a group's structure is its first member's
    per_slot = lambda table: np.ascontiguousarray(np.moveaxis(table[agent], 0, -1))  # noqa: E731
    return dict(
        slot_env=np.tile(np.arange(n_env, dtype=np.int64), codes.shape[0]), slot_agent=agent,
        blocks=np.array(blocks, np.int64).reshape(-1, 3),
        g_codes=np.ascontiguousarray(codes[lead], np.int64),
        g_input=np.ascontiguousarray(terms[lead][..., P_INPUT], np.int64),
        g_dist_on=np.ascontiguousarray(dist[lead][..., D_AMP] != 0.0),
        **{f"g_{name}_on": np.ascontiguousarray(flags[lead])
           for name, flags in zip(("gain", "bias", "chgain", "inj"), on)},
        s_plant=per_slot(np.ascontiguousarray(terms[..., [P_COEF, P_FREQ]], np.float64)),
        s_dist=per_slot(np.ascontiguousarray(dist, np.float64)),
    )  # fmt: skip


def make_params(codes, terms, dist, gain, bias, chgain, inj, t_max=0.0,
                layouts: dict | None = None) -> KernelParams:  # fmt: skip
    """:class:`KernelParams` from the core's arrays (per-env rows given env first, ``(E, N, K,
    W)``); ``t_max`` the latest time the kernel will see (the episode's end). ``layouts``: a
    dict the caller keeps to reuse the slot layouts already built for the same ``codes``,
    ``terms`` and ``dist`` (a core rebuilds its parameters after every reset that redraws
    rows; the layout changes only with the batch size and the slots in use)."""
    t_args = [(dist[..., D_FREQ], dist[..., D_PHASE]), (gain[..., G_FREQ], gain[..., G_PHASE]),
              (bias[..., B_FREQ], bias[..., B_PHASE]), (inj[..., J_FREQ], inj[..., J_PHASE])]  # fmt: skip
    reach = max((float(np.max(np.abs(f) * t_max + np.abs(ph), initial=0.0)) for f, ph in t_args))
    trig = np.isin(codes, TRIG_CODES)
    x_scale = float(np.max(np.abs(terms[..., P_FREQ]) * trig, initial=1.0))
    x_scale = max(x_scale, float(np.max(np.abs(gain[..., G_STATE_COEF]), initial=0.0)))
    x_scale = max(x_scale, float(np.max(np.abs(inj[..., J_STATE_COEF]), initial=0.0)), 1.0)
    on = slots_in_use(gain, bias, chgain, inj)
    key = (gain.shape[0], *(flags.tobytes() for flags in on))  # the groups follow from these
    members, layout = (None, None) if layouts is None else layouts.get(key, (None, None))
    if layout is None:
        members = groups(codes, terms, dist, on)
        layout = slot_layout(codes, terms, dist, on, members, gain.shape[0], BLOCK)
        if layouts is not None:
            layouts[key] = members, layout
    slots = SlotParams(
        x_scale, **layout, **{name: _slot_rows(rows, members) for name, rows in
                              (("gain", gain), ("bias", bias), ("chgain", chgain), ("inj", inj))},
    )  # fmt: skip
    return KernelParams(slots, not reach <= FAST_RANGE)
