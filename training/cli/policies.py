"""``--policy`` on the command line: a trained run directory (or its ``model.zip``) or
``package.module:function``, named here and handed to :mod:`training.evaluation` as a
:class:`~training.evaluation.methods.Method` that loads it (through :mod:`training.policy` for
a run, so evaluating analytic controllers never imports torch)."""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence
from pathlib import Path

from controllers.callable import load_callable
from training.evaluation.methods import Method


def _load_run(path: str):
    from training.policy import load_policy

    return load_policy(path)


def is_callable_spec(spec: str) -> bool:
    """``package.module:function`` (and not the path of an existing file or folder)."""
    return ":" in spec and not Path(spec).exists()


def policy_method(spec: str | Path) -> Method:
    """The :class:`Method` of one ``--policy`` value (its name: the function, or the run's
    folder); ``ValueError`` if it names nothing."""
    spec = str(spec)
    if is_callable_spec(spec):
        return Method(spec.rsplit(":", 1)[-1], "policy", spec, "",
                      functools.partial(load_callable, spec))  # fmt: skip
    path = Path(spec)
    if not path.exists():
        raise FileNotFoundError(
            f"policy {spec} does not exist (no run directory, model file or package.module:function)"
        )
    zip_path = path / "model.zip" if path.is_dir() else path
    digest = hashlib.sha256(zip_path.read_bytes()).hexdigest() if zip_path.exists() else ""
    name = path.name if path.is_dir() else path.parent.name
    return Method(name, "policy", str(path.resolve()), digest, functools.partial(_load_run, spec))


def parse_groups(policies: Sequence[str]) -> list[tuple[str | None, list[str]]]:
    """``RUN`` or ``NAME=RUN1,RUN2,...`` items -> ``[(NAME or None, [run sources])]``; a plain
    ``RUN`` is a method of its own, named after its folder (``mas-envs benchmark``)."""
    items, names = [], set()
    for item in policies:
        name, sep, rest = str(item).partition("=")
        if sep and ":" not in name and "/" not in name:
            runs = [r for r in rest.split(",") if r]
            if not name or not runs:
                raise ValueError(
                    f"--policy {item!r}: write NAME=RUN1,RUN2,... (runs of one method)"
                )
            if name in names:
                raise ValueError(f"--policy {item!r}: the method {name!r} is given twice")
            names.add(name)
            items.append((name, runs))
        else:
            items.append((None, [str(item)]))
    return items


def defender_policy(spec: str, core):
    """The defender of an adversary game (entry point ``mas_envs.defenders``): a controller
    name, a trained run or ``package.module:function``, built for and bound to ``core``;
    ``ValueError`` (one line) when it cannot run on the core's scenario."""
    import controllers
    from training.evaluation.episodes import build_policy

    if spec in controllers.list_controllers():
        return build_policy(spec, core, None)
    if not is_callable_spec(spec) and not Path(spec).exists():
        raise ValueError(
            f"defender {spec!r} is neither a controller ({', '.join(controllers.list_controllers())}), "
            "a run directory nor package.module:function"
        )
    pol = policy_method(spec).load()
    try:
        return build_policy(pol, core, None)
    except (ValueError, KeyError) as exc:
        msg = " ".join(str(exc.args[0] if exc.args else exc).split())
        raise ValueError(f"defender {spec!r} cannot run on scenario {core.scenario.name!r}: "
                         f"{msg}") from None  # fmt: skip
