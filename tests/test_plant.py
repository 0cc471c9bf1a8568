"""The plant terms (mas_envs/core/plant.py): the term table is the one docs/model.md lists."""

from __future__ import annotations

from tests.conftest import ROOT


def test_the_term_table_is_what_the_docs_list():
    """docs/model.md §1 lists every plant-term kind of TERM_KINDS with its code and formula."""

    from mas_envs.core.plant import TERM_KINDS

    doc = (ROOT / "docs" / "model.md").read_text()
    for kind, (code, formula, _) in TERM_KINDS.items():
        row = next((r for r in doc.splitlines() if r.startswith(f"| `{kind}` | {code} |")), "")
        assert row.endswith(f"| `{formula}` |"), kind
