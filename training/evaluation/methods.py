"""The methods of an evaluation — analytic controllers by name and policies — resolved once, the
same way for ``compare``, ``sweep`` and ``benchmark``.

Evaluation never loads a trained run itself: whoever names one (the command line, a user) builds
the policy through :mod:`training` and hands it down, either as the policy object or as a
:class:`Method` whose ``load`` builds it (a sweep's Ray workers call ``load`` where they run, so
it must pickle: a module-level function or a ``functools.partial`` of one).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import controllers as ctl
from mas_envs.config.validation import check_choice

#: the kinds of :class:`Method`
KINDS = ("controller", "policy")
#: every registered analytic controller (compare's and benchmark's default methods)
ALL_CONTROLLERS = tuple(ctl.CONTROLLERS)


@dataclass(frozen=True)
class Method:
    """One method of an evaluation.

    ``kind`` ``"controller"``: ``source`` is the controller's registered name. ``kind``
    ``"policy"``: ``source`` names where the policy comes from (a run directory's absolute
    path, ``package.module:function``, or the policy's own name), ``digest`` identifies its
    content (a run's ``model.zip`` SHA-256; ``""`` if unknown) and ``load()`` builds it.
    """

    name: str
    kind: str
    source: str
    digest: str = ""
    load: Callable[[], Any] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_choice("kind", self.kind, KINDS)
        if self.kind == "policy" and self.load is None:
            raise ValueError(f"policy method {self.name!r} needs load(), the function building it")

    def to_dict(self) -> dict[str, str]:
        """``{name, kind, source, digest}``: what identifies the method in a manifest."""
        return {"name": self.name, "kind": self.kind, "source": self.source, "digest": self.digest}

    def renamed(self, name: str) -> Method:
        return Method(name, self.kind, self.source, self.digest, self.load)


def check_controllers(names: Sequence[str]) -> None:
    """Every name a registered controller, or the registry's did-you-mean ``ValueError``."""
    for name in names:
        if name not in ctl.CONTROLLERS:
            ctl.make(name, None)  # raises the did-you-mean error before any work


def _same(policy: Any) -> Any:
    return policy


def as_method(policy: Any) -> Method:
    """A :class:`Method` as it is, or a policy object (anything with ``act_batch``) as one."""
    if isinstance(policy, Method):
        if policy.kind != "policy":
            raise ValueError(f"{policy.name!r} is a controller; give controllers by name")
        return policy
    if hasattr(policy, "act_batch"):
        name = str(getattr(policy, "name", type(policy).__name__))
        return Method(name, "policy", name, "", functools.partial(_same, policy))
    raise TypeError(
        f"policy {policy!r} is neither a policy object nor an training.evaluation.methods.Method; load "
        "a trained run with training.load_policy(path) (or controllers.load_callable("
        "'package.module:function')) and pass the policy"
    )


def resolve(controllers: Sequence[str], policies: Sequence[Any], what: str = "evaluate"
            ) -> list[Method]:  # fmt: skip
    """The controllers (checked by name) then the policies, as :class:`Method` with unique
    names (a repeated name gets ``#2``, ``#3``, …: two runs whose folders share a name)."""
    controllers = list(controllers)
    if not controllers and not policies:
        raise ValueError(f"nothing to {what}: give --controllers and/or --policy")
    check_controllers(controllers)
    methods = [Method(n, "controller", n) for n in controllers] + [as_method(p) for p in policies]
    return unique_names(methods)


def unique_names(methods: Sequence[Method]) -> list[Method]:
    seen: dict[str, int] = {}
    out = []
    for m in methods:
        if m.name in seen:
            seen[m.name] += 1
            m = m.renamed(f"{m.name}#{seen[m.name]}")
        else:
            seen[m.name] = 1
        out.append(m)
    return out


_LOADED: dict[tuple[str, str], Any] = {}


def policy_of(method: Method) -> Any:
    """What :func:`training.evaluation.rollout.start_episodes` takes: the controller's name, or the
    method's policy (built once per process, by ``(source, digest)``)."""
    if method.kind == "controller":
        return method.source
    if isinstance(method.load, functools.partial) and method.load.func is _same:
        return method.load()  # a policy object handed down as it is
    key = (method.source, method.digest)
    if key not in _LOADED:
        _LOADED[key] = method.load()
    return _LOADED[key]
