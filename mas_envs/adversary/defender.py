"""The defender of an adversary game, from what ``mas-envs compare --policy`` accepts.

A policy object (anything with ``act_batch(obs (E, N, D)) -> (E, N)``, optionally ``bind``)
is bound to the game's core and used as it is. A string — a controller name, a trained run's
directory or ``package.module:function`` — is resolved by the resolver registered under the
entry-point group ``mas_envs.defenders`` (the ``training`` package registers
``training.cli.policies:defender_policy``), so the simulation layer names no layer above it.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import Any

#: the entry-point group of defender resolvers: ``resolver(spec, core) -> bound policy``
GROUP = "mas_envs.defenders"


def resolve_defender(defender: Any, core: Any) -> Any:
    """``defender`` (a policy or a string) as a policy bound to ``core``; ``ValueError`` (one
    line) when it cannot run on the core's scenario."""
    if isinstance(defender, str):
        found = list(entry_points(group=GROUP))
        if not found:
            raise ValueError(
                f"defender {defender!r}: no resolver for names is installed (entry-point group "
                f"{GROUP!r}; install mas-envs, whose training package registers one), pass a "
                "policy object instead"
            )
        return found[0].load()(defender, core)
    if not hasattr(defender, "act_batch"):
        raise TypeError(f"defender must be a name or a policy with act_batch, got {defender!r}")
    if hasattr(defender, "bind"):
        try:
            defender.bind(core)
        except (ValueError, KeyError) as exc:
            msg = " ".join(str(exc.args[0] if exc.args else exc).split())
            raise ValueError(f"defender {getattr(defender, 'name', defender)!r} cannot run on "
                             f"scenario {core.scenario.name!r}: {msg}") from None  # fmt: skip
    return defender
