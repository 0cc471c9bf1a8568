"""Griffe extension for the API reference: Sphinx roles in docstrings become cross-references.

The project's docstrings are Markdown-like prose that name other objects with Sphinx roles
(``:func:`parallel_env```, ``:class:`~mas_envs.batched.StepResult```, ``:mod:`training```).
mkdocstrings does not read roles, so this extension rewrites each one, once the package is
loaded (static analysis, nothing is imported), into an *optional* autorefs reference:

    <autoref identifier="mas_envs.presets.make_scenario" optional><code>make_scenario</code></autoref>

mkdocs-autorefs turns it into a link when the object is rendered somewhere on the site and
into plain code text otherwise (optional references never warn, so a role naming an object the
API pages do not show cannot fail the strict build). Names are resolved as Sphinx would: an
absolute dotted path, or a name in the scope of the object whose docstring it is (its members,
its module's imports, its parents). ``~`` shows the last component only; ``title <target>``
shows the title.

Loaded by mkdocstrings-python (``extensions:`` in mkdocs.yml, a path relative to it).
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

#: ``:role:`text``` with an optional ``py:`` domain; text is ``target``, ``~target`` or
#: ``title <target>``
ROLE = re.compile(
    r":(?:py:)?(?P<role>mod|func|class|meth|data|attr|exc|obj|const|type):"
    r"`(?P<text>[^`\n]+)`"
)


def _split(text: str) -> tuple[str, str]:
    """``(title, target)`` of a role's text."""
    text = text.strip()
    m = re.fullmatch(r"(?P<title>.+?)\s*<(?P<target>[^<>]+)>", text)
    if m:
        return m["title"], m["target"].strip()
    short = text.startswith("~")
    target = text.lstrip("~").lstrip(".")
    title = target.rsplit(".", 1)[-1] if short else target
    return title, target


def resolve(obj: Any, target: str, roots: set[str]) -> str:
    """The full path ``target`` names in the scope of ``obj`` (the target itself when it is
    absolute or cannot be resolved: an optional reference then renders as code)."""
    target = target.rstrip("()")
    head, _, rest = target.partition(".")
    if head in roots:
        return target
    try:
        full = obj.resolve(head)
    except Exception:  # NameResolutionError, alias errors: leave it as written
        return target
    return f"{full}.{rest}" if rest else full


def rewrite(text: str, obj: Any, roots: set[str]) -> str:
    """``text`` with every role replaced by an optional autorefs reference."""

    def sub(m: re.Match) -> str:
        title, target = _split(m["text"])
        ident = resolve(obj, target, roots)
        return (
            f'<autoref identifier="{html.escape(ident, quote=True)}" optional>'
            f"<code>{html.escape(title)}</code></autoref>"
        )

    return ROLE.sub(sub, text)


def _walk(obj: Any, seen: set[int]):
    if id(obj) in seen:
        return
    seen.add(id(obj))
    yield obj
    for member in list(obj.members.values()):
        if member.is_alias:  # the target carries the docstring (and may be external)
            continue
        yield from _walk(member, seen)


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles of every docstring of a loaded package (see the module)."""

    def on_package(self, *, pkg: Any, loader: Any, **kwargs: Any) -> None:
        roots = set(loader.modules_collection.members) | {pkg.name}
        for obj in _walk(pkg, set()):
            doc = obj.docstring
            if doc is not None and ":" in doc.value:
                doc.value = rewrite(doc.value, obj, roots)
