"""Which scenarios may share one batched core: everything but :data:`PER_ENV_FIELDS` (faults,
attacks, initial state) must be equal. A sweep groups its cells by :func:`shared_part`;
:class:`~mas_envs.batched.BatchedCore` checks its per-env scenarios with
:func:`check_env_scenarios`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mas_envs.core.attacks import BoundedInjection
from mas_envs.core.families import FAMILIES
from mas_envs.scenario import Scenario

#: the parts of a scenario that envs of one core may differ in (dotted paths of its data)
PER_ENV_FIELDS = ("name", "description", "random_init", "initial_state", "faults",
                  "attacks.sensor", "attacks.channel", "attacks.dos.duty_cycle",
                  "attacks.dos.mean_duration", "attacks.dos.intervals", "attacks.dos.onset",
                  "attacks.dos.end")  # fmt: skip


def shared_part(sc: Scenario) -> dict:
    """``sc``'s data without :data:`PER_ENV_FIELDS`: what envs of one core must share."""
    data = sc.to_dict()
    for path in PER_ENV_FIELDS:
        *parents, last = path.split(".")
        node = data
        for p in parents:
            node = node.get(p) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(last, None)
    return data


def check_env_scenarios(sc: Scenario, env_scenarios: Sequence[Scenario], n_envs: int):
    """``env_scenarios`` as a tuple after checking there is one per env and each shares
    everything but :data:`PER_ENV_FIELDS` with ``sc``."""
    scs = tuple(env_scenarios)
    if len(scs) != n_envs:
        raise ValueError(f"got {len(scs)} env scenarios for {n_envs} envs; need one per env")
    ref = shared_part(sc)
    seen = {id(sc)}
    for e, s in enumerate(scs):
        if not isinstance(s, Scenario):
            raise TypeError(f"env_scenarios[{e}] is {type(s).__name__}, not a Scenario")
        if id(s) in seen:
            continue
        seen.add(id(s))
        other = shared_part(s)
        if other != ref:
            where = _first_difference(ref, other)
            raise ValueError(
                f"env_scenarios[{e}] ({s.name}) differs from {sc.name} in {where}; envs of one "
                "core may differ only in faults, attacks and the initial state"
            )
    return scs


def _first_difference(a: Any, b: Any, path: str = "") -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            if a.get(k) != b.get(k):
                return _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else k)
    return path or "its data"


def family_items(sc: Scenario) -> dict[str, tuple]:
    """The components of ``sc`` in each family of :data:`~mas_envs.core.families.FAMILIES`."""
    channel = sc.attacks.channel
    return {
        "gain": sc.faults.gain,
        "bias": sc.faults.bias,
        "sensor": sc.attacks.sensor,
        "chgain": tuple(c for c in channel if not isinstance(c, BoundedInjection)),
        "inj": tuple(c for c in channel if isinstance(c, BoundedInjection)),
    }


def row_components(sc: Scenario) -> tuple:
    """``(name, items, neutral)`` of each family of ``sc``, in the families' order."""
    items = family_items(sc)
    return tuple((name, items[name], f.neutral_row()) for name, f in FAMILIES.items())
