"""mkdocs hook: numbers in the pages come from the committed benchmark results.

A page writes ``{{ results("FILE.json", "dotted.key.path") }}`` or, with a Python format spec,
``{{ results("FILE.json", "dotted.key.path", ".2f") }}``; the hook replaces it with the value
at that path of ``benchmarks/results/FILE.json`` (relative to the repository root, the parent
of ``docs_dir``). Path components are dict keys or, on a list, integer indices (negative
ones count from the end); a key that itself contains dots (``batched_4096_rk4_h2.5ms``) is
matched whole, the longest key that fits first. Single or double quotes both work.

A missing file, a missing key, a value that is an object or a list, or a format spec the
value does not take raises :class:`ResultsError` naming the page, the file and the key, so
the build stops (``mkdocs build`` aborts on a hook error, strict or not) instead of printing
a stale or empty number. ``tests/test_docs_hooks.py`` resolves every placeholder of every page
against the committed files, so a renamed key fails the test run too.

:func:`render` is the whole logic and needs nothing but the standard library (the tests import
this file by path); only :func:`on_page_markdown` knows about mkdocs.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

#: where FILE.json is looked up, relative to the repository root
RESULTS_DIR = Path("benchmarks") / "results"

_STR = r"""(?:"(?P<{0}>[^"]*)"|'(?P<{0}_s>[^']*)')"""
#: ``{{ results("FILE", "key.path"[, "spec"]) }}``
PLACEHOLDER = re.compile(
    r"\{\{\s*results\(\s*"
    + _STR.format("file")
    + r"\s*,\s*"
    + _STR.format("key")
    + r"\s*(?:,\s*"
    + _STR.format("spec")
    + r"\s*)?\)\s*\}\}"
)


class ResultsError(KeyError):
    """A placeholder that names a missing file or key, or a value it cannot format."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0]) if self.args else ""


def _group(m: re.Match, name: str) -> str | None:
    value = m.group(name)
    return value if value is not None else m.group(f"{name}_s")


def placeholders(text: str) -> list[tuple[str, str, str | None]]:
    """Every ``(file, key, spec)`` placeholder of ``text``, in order."""
    return [(_group(m, "file"), _group(m, "key"), _group(m, "spec"))
            for m in PLACEHOLDER.finditer(text)]  # fmt: skip


def lookup(data: Any, key: str) -> Any:
    """The value at dotted ``key`` of ``data``; ``KeyError`` names the first component that
    is missing."""
    parts = key.split(".") if key else []
    node, done = data, []
    i = 0
    while i < len(parts):
        if isinstance(node, dict):
            for j in range(len(parts), i, -1):  # the longest key that exists (keys with dots)
                name = ".".join(parts[i:j])
                if name in node:
                    node, i = node[name], j
                    done.append(name)
                    break
            else:
                where = ".".join(done) or "the top level"
                raise KeyError(
                    f"no key {parts[i]!r} under {where} (keys there: "
                    f"{', '.join(map(str, list(node)[:20]))})"
                )
        elif isinstance(node, list):
            try:
                index = int(parts[i])
            except ValueError:
                raise KeyError(
                    f"{'.'.join(done)} is a list; {parts[i]!r} is not an index"
                ) from None
            if not -len(node) <= index < len(node):
                raise KeyError(
                    f"index {index} out of range: {'.'.join(done)} has {len(node)} items"
                )
            node = node[index]
            done.append(parts[i])
            i += 1
        else:
            raise KeyError(f"{'.'.join(done)} is a {type(node).__name__}, not an object or a list")
    return node


def render(text: str, root: Path, page: str = "<text>", cache: dict | None = None) -> str:
    """``text`` with every placeholder replaced by its value, the files read from
    ``root / benchmarks/results``; ``page`` names the text in errors; ``cache`` (file name ->
    parsed JSON) may be shared between calls."""
    cache = {} if cache is None else cache
    root = Path(root)

    def value_of(m: re.Match) -> str:
        file, key, spec = _group(m, "file"), _group(m, "key"), _group(m, "spec")
        where = f"{page}: {m.group(0)}"
        if file not in cache:
            path = root / RESULTS_DIR / file
            try:
                cache[file] = json.loads(path.read_text(encoding="utf-8"))
            except FileNotFoundError:
                raise ResultsError(f"{where}: file {RESULTS_DIR / file} does not exist") from None
            except (OSError, ValueError) as exc:
                raise ResultsError(f"{where}: cannot read {RESULTS_DIR / file}: {exc}") from None
        try:
            value = lookup(cache[file], key)
        except KeyError as exc:
            raise ResultsError(
                f"{where}: key {key!r} not found in {RESULTS_DIR / file}: {exc.args[0]}"
            ) from None
        if isinstance(value, (dict, list)):
            raise ResultsError(
                f"{where}: key {key!r} of {RESULTS_DIR / file} is a "
                f"{'list' if isinstance(value, list) else 'object'}, not a value"
            )
        if value is None:
            raise ResultsError(f"{where}: key {key!r} of {RESULTS_DIR / file} is null")
        try:
            return format(value, spec) if spec else str(value)
        except (TypeError, ValueError) as exc:
            raise ResultsError(
                f"{where}: key {key!r} of {RESULTS_DIR / file}: value {value!r} does not take "
                f"the format spec {spec!r} ({exc})"
            ) from None

    return PLACEHOLDER.sub(value_of, text)


# ---------------------------------------------------------------------- mkdocs hook
_cache: dict = {}


def on_pre_build(config, **kwargs) -> None:
    _cache.clear()  # `mkdocs serve` rebuilds: read the files again


def on_page_markdown(markdown: str, page, config, files, **kwargs) -> str:
    from mkdocs.exceptions import PluginError

    root = Path(config["docs_dir"]).resolve().parent
    try:
        return render(markdown, root, page.file.src_uri, _cache)
    except ResultsError as exc:
        raise PluginError(f"results hook: {exc}") from None
