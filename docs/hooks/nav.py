"""mkdocs hook: the "Negative results" section of the navigation lists every page in
``docs/negative-results/``.

mkdocs.yml names the section with an empty list (``- Negative results: []``); this hook fills
it, at configuration time, with every ``negative-results/*.md`` file in name order (each
titled by its first heading), so a page added there appears in the navigation without an edit
of mkdocs.yml, and the section disappears when the folder is empty.
"""

from __future__ import annotations

from pathlib import Path

SECTION = "Negative results"
FOLDER = "negative-results"


def section_pages(docs_dir: Path) -> list[str]:
    """The nav entries of the section: the folder's pages, ``index.md`` first."""
    folder = Path(docs_dir) / FOLDER
    if not folder.is_dir():
        return []
    names = sorted(p.name for p in folder.glob("*.md"))
    names.sort(key=lambda n: n != "index.md")
    return [f"{FOLDER}/{n}" for n in names]


def fill(nav: list, pages: list[str]) -> list:
    """``nav`` with the section's children set to ``pages`` (dropped when there are none)."""
    out = []
    for item in nav:
        if isinstance(item, dict) and len(item) == 1:
            ((title, value),) = item.items()
            if title == SECTION:
                if pages:
                    out.append({title: list(pages)})
                continue
            if isinstance(value, list):
                item = {title: fill(value, pages)}
        out.append(item)
    return out


def on_config(config, **kwargs):
    if config["nav"]:
        config["nav"] = fill(config["nav"], section_pages(Path(config["docs_dir"])))
    return config
