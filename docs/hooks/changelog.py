"""mkdocs hook: ``docs/changelog.md`` shows the repository's ``CHANGELOG.md``.

``CHANGELOG.md`` lives at the repository root, outside ``docs_dir``, so the page holds a title
and the marker ``<!-- changelog -->``, which this hook replaces with the file's content (its
own first ``# `` title dropped, its links to ``docs/…`` pages made relative to the site). If
the file does not exist, the page says where the changes are recorded instead.
"""

from __future__ import annotations

import re
from pathlib import Path

MARKER = "<!-- changelog -->"
PAGE = "changelog.md"
SOURCE = "CHANGELOG.md"

FALLBACK = (
    "The repository has no `CHANGELOG.md` yet: see `CHANGELOG.md` at the root of the "
    "repository once it exists, and the git history (`git log`) until then."
)


def changelog_markdown(root: Path) -> str:
    """The Markdown that replaces the marker, read from ``root / CHANGELOG.md``."""
    path = Path(root) / SOURCE
    if not path.is_file():
        return FALLBACK
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    if lines and lines[0].startswith("# "):  # the page has its own title
        lines = lines[1:]
    text = "\n".join(lines).strip() + "\n"
    # links written for the repository root: docs/x.md -> x.md (the page sits in docs/)
    return re.sub(r"\]\(docs/", "](", text)


def on_page_markdown(markdown: str, page, config, files, **kwargs) -> str:
    if page.file.src_uri != PAGE:
        return markdown
    root = Path(config["docs_dir"]).resolve().parent
    return markdown.replace(MARKER, changelog_markdown(root))
