"""The documentation site's build hooks (docs/hooks/), tested without building the site.

* ``results.py``: ``{{ results("FILE.json", "key.path", ".2f") }}`` placeholders — the value,
  the format spec, list indices, keys with dots, and a missing file or key raising with the
  page, file and key named; and every placeholder of every page resolving against the
  committed ``benchmarks/results/*.json``, so a renamed key fails the test run, not only the
  site build.
* ``cli_reference.py``: every argument of every ``mas-envs`` subcommand has a help string, and
  the generated page mentions every option string.
* ``changelog.py``: the page's content with and without a ``CHANGELOG.md``.

The hooks are imported by path (``docs/`` is no package); only the test of the mkdocs entry
point needs mkdocs and is skipped without it.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[1]
HOOKS = ROOT / "docs" / "hooks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"docs_hooks_{name}", HOOKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


results = _load("results")
cli_reference = _load("cli_reference")
changelog = _load("changelog")


# ---------------------------------------------------------------------- results placeholders
@pytest.fixture
def root(tmp_path):
    folder = tmp_path / "benchmarks" / "results"
    folder.mkdir(parents=True)
    data = {
        "speed": {"batched": {"64": 2500205.9985, "4096": 6255099.51}, "ratio": 11.5712},
        "rows": [{"n_envs": 1, "s": 0.25}, {"n_envs": 64, "s": 0.125}],
        "batched_4096_rk4_h2.5ms": 3521391.449,
        "name": "step_profile",
        "count": 7,
    }
    (folder / "bench.json").write_text(json.dumps(data))
    return tmp_path


def test_results_value_and_format_spec(root):
    text = 'ratio {{ results("bench.json", "speed.ratio") }}x, {{ results("bench.json", "speed.ratio", ".2f") }}'
    assert results.render(text, root) == "ratio 11.5712x, 11.57"
    assert (
        results.render('{{results("bench.json","speed.batched.64",",.0f")}}', root) == "2,500,206"
    )
    assert results.render("{{ results('bench.json', 'name') }}", root) == "step_profile"
    assert results.render('{{ results("bench.json", "count", "03d") }}', root) == "007"


def test_results_list_index_and_dotted_key(root):
    assert results.render('{{ results("bench.json", "rows.1.n_envs") }}', root) == "64"
    assert results.render('{{ results("bench.json", "rows.-1.s", ".3f") }}', root) == "0.125"
    # a key that contains dots is matched whole
    got = results.render('{{ results("bench.json", "batched_4096_rk4_h2.5ms", ".0f") }}', root)
    assert got == "3521391"


def test_results_leaves_other_text_alone(root):
    text = "no placeholder here, {{ other }} and {{ results }} stay\n"
    assert results.render(text, root) == text


@pytest.mark.parametrize(
    "placeholder, named",
    [
        ('{{ results("bench.json", "speed.missing") }}', "speed.missing"),
        ('{{ results("bench.json", "rows.5.s") }}', "rows.5.s"),
        ('{{ results("bench.json", "rows.first") }}', "rows.first"),
        ('{{ results("bench.json", "speed") }}', "speed"),  # an object, not a value
        ('{{ results("bench.json", "name", ".2f") }}', "name"),  # a string takes no .2f
    ],
)
def test_results_bad_key_raises_naming_page_file_and_key(root, placeholder, named):
    with pytest.raises(results.ResultsError) as err:
        results.render(f"text {placeholder} text", root, page="benchmark.md")
    msg = str(err.value)
    assert "benchmark.md" in msg and "bench.json" in msg and repr(named) in msg


def test_results_missing_file_raises_naming_it(root):
    with pytest.raises(results.ResultsError, match=r"page\.md.*nothing\.json"):
        results.render('{{ results("nothing.json", "a") }}', root, page="page.md")


def _pages() -> list[Path]:
    return sorted((ROOT / "docs").rglob("*.md"))


def test_every_placeholder_in_the_docs_resolves():
    """Each page's placeholders against the committed benchmarks/results/*.json."""
    cache: dict = {}
    found = 0
    for page in _pages():
        text = page.read_text(encoding="utf-8")
        found += len(results.placeholders(text))
        out = results.render(text, ROOT, page=str(page.relative_to(ROOT)), cache=cache)
        assert "{{ results(" not in out and "{{results(" not in out, page
    assert found > 0  # the environment pages quote measured throughput


def test_results_hook_entry_point_fails_the_build():
    pytest.importorskip("mkdocs")
    from mkdocs.exceptions import PluginError

    page = SimpleNamespace(file=SimpleNamespace(src_uri="environments/vector.md"))
    config = {"docs_dir": str(ROOT / "docs")}
    ok = results.on_page_markdown(
        '{{ results("env_throughput.json", "sim_dt") }}', page, config, None
    )
    assert ok == "0.01"
    with pytest.raises(PluginError, match=r"environments/vector\.md.*no_such_key"):
        results.on_page_markdown('{{ results("env_throughput.json", "no_such_key") }}', page,
                                 config, None)  # fmt: skip


# ---------------------------------------------------------------------- CLI reference
def _commands():
    parser = cli_reference.build_parser()
    return parser, cli_reference.subcommands(parser)


def _undocumented() -> list[str]:
    _, subs = _commands()
    return [f"{name} {'/'.join(a.option_strings) or a.dest}"
            for name, _, sub in subs for a in cli_reference.arguments(sub)
            if not (a.help and a.help.strip())]  # fmt: skip


def test_every_subcommand_has_a_help_line():
    _, subs = _commands()
    assert [name for name, _, _ in subs]  # the parser has subcommands
    assert [name for name, help_, _ in subs if not help_.strip()] == []


def test_every_argument_of_every_subcommand_has_help():
    assert _undocumented() == []


def test_cli_reference_mentions_every_option_string():
    parser, subs = _commands()
    page = cli_reference.render_reference(parser)
    for action in cli_reference.arguments(parser):  # the options before the command
        for opt in action.option_strings:
            assert f"`{opt}`" in page, f"mas-envs {opt} is missing from the CLI reference"
    for name, _, sub in subs:
        assert f"## `mas-envs {name}`" in page
        assert cli_reference.usage(sub).splitlines()[0] in page
        for action in cli_reference.arguments(sub):
            for opt in action.option_strings or [action.dest]:
                assert f"`{opt}`" in page, f"{name} {opt} is missing from the CLI reference"
            for choice in action.choices or ():
                assert f"`{choice}`" in page


def test_cli_reference_table_cells_are_safe():
    p = argparse.ArgumentParser(prog="tool")
    sub = p.add_subparsers(dest="command").add_parser("run", help="run it")
    sub.add_argument("--mode", choices=["a", "b"], default="a", help="a | b, default %(default)s")
    sub.add_argument("--flag", action="store_true")
    sub.add_argument("--item", action="append", metavar="K=V")
    page = cli_reference.render_reference(p)
    row = next(line for line in page.splitlines() if line.startswith("| `--mode`"))
    assert "a \\| b, default a" in row and row.count(" | ") == 4
    assert "| `--flag` |  | off |" in page
    assert "`K=V`" in page and "repeatable" in page


def test_cli_page_has_the_marker():
    assert cli_reference.MARKER in (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")


# ---------------------------------------------------------------------- changelog
def test_changelog_with_and_without_file(tmp_path):
    assert "CHANGELOG.md" in changelog.changelog_markdown(tmp_path)
    (tmp_path / "CHANGELOG.md").write_text(
        "# Changelog\n\n## 0.2.0\n\nSee [model](docs/model.md).\n"
    )
    got = changelog.changelog_markdown(tmp_path)
    assert got.startswith("## 0.2.0") and "](model.md)" in got and "# Changelog" not in got


# ---------------------------------------------------------------------- navigation
def test_negative_results_section_lists_the_folder(tmp_path):
    nav_hook = _load("nav")
    nav = [{"Home": "index.md"}, {"Results": ["a.md", {"Negative results": []}]}]
    assert nav_hook.fill(nav, []) == [{"Home": "index.md"}, {"Results": ["a.md"]}]
    (tmp_path / "negative-results").mkdir()
    for name in ("b.md", "index.md", "a.md", "notes.txt"):
        (tmp_path / "negative-results" / name).write_text("# x\n")
    pages = nav_hook.section_pages(tmp_path)
    assert pages == ["negative-results/index.md", "negative-results/a.md", "negative-results/b.md"]
    assert nav_hook.fill(nav, pages)[1] == {"Results": ["a.md", {"Negative results": pages}]}


# ---------------------------------------------------------------------- docstring roles
def test_sphinx_roles_become_optional_cross_references():
    pytest.importorskip("griffe")
    roles = _load("griffe_roles")

    class Obj:  # resolves names the way griffe's Object.resolve does, or raises
        def resolve(self, name):
            if name == "parallel_env":
                return "mas_envs.envs.parallel.parallel_env"
            raise KeyError(name)

    text = ("See :func:`parallel_env`, :class:`~mas_envs.batched.StepResult`, :mod:`unknown` "
            "and :meth:`the reset <mas_envs.BatchedCore.reset>`.")  # fmt: skip
    got = roles.rewrite(text, Obj(), {"mas_envs"})
    assert ":func:" not in got and ":class:" not in got and ":mod:" not in got
    assert ('<autoref identifier="mas_envs.envs.parallel.parallel_env" optional>'
            "<code>parallel_env</code></autoref>") in got  # fmt: skip
    assert 'identifier="mas_envs.batched.StepResult" optional><code>StepResult</code>' in got
    assert 'identifier="unknown" optional><code>unknown</code>' in got
    assert 'identifier="mas_envs.BatchedCore.reset" optional><code>the reset</code>' in got
