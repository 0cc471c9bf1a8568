"""mkdocs hook: the CLI reference page is generated from the real argument parser.

``docs/cli.md`` holds a title, an introduction and the marker ``<!-- cli-reference -->``;
this hook replaces the marker with one section per ``mas-envs`` subcommand, built from
:func:`training.cli.main.build_parser`: its help, its description, its usage line and a
table of every argument (option strings, metavar, default, choices, help). The page can
therefore not drift from the command line: a new flag appears on the next build.

:func:`render_reference` is the whole logic and needs only argparse and the project (the
tests import this file by path); :func:`on_page_markdown` is the mkdocs entry point.
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

MARKER = "<!-- cli-reference -->"
#: the page whose marker is replaced (relative to docs_dir)
PAGE = "cli.md"
#: the width usage lines are wrapped at (a fixed width: the page must not depend on the terminal)
WIDTH = 88


def build_parser() -> argparse.ArgumentParser:
    root = Path(__file__).resolve().parents[2]  # docs/hooks/ -> the repository
    if str(root) not in sys.path:  # a checkout that is not installed
        sys.path.insert(0, str(root))
    from training.cli.main import build_parser as build

    return build()


def subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """``(name, help, subparser)`` of every subcommand, in the parser's order."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                out.append((name, helps.get(name, ""), sub))
    return out


def arguments(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The documented arguments of ``parser``: everything but ``-h/--help`` and subparsers."""
    return [a for a in parser._actions
            if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]  # fmt: skip


def help_text(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    """The action's help as ``--help`` prints it (``%(default)s`` and friends expanded)."""
    if not action.help or action.help == argparse.SUPPRESS:
        return ""
    try:
        return parser._get_formatter()._expand_help(action)
    except (TypeError, ValueError, KeyError):
        return action.help


def usage(parser: argparse.ArgumentParser) -> str:
    """The usage line(s), wrapped at :data:`WIDTH` columns."""
    formatter = argparse.HelpFormatter(parser.prog, width=WIDTH)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return formatter.format_help().strip()


def _cell(text: str) -> str:
    """``text`` made safe for a Markdown table cell."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _code(text: object) -> str:
    text = str(text)
    tick = "``" if "`" in text else "`"
    pad = " " if "`" in text else ""
    return f"{tick}{pad}{text}{pad}{tick}".replace("|", "\\|")


def _metavar(action: argparse.Action) -> str:
    if action.nargs == 0:
        return ""
    if action.metavar is not None:
        return action.metavar if isinstance(action.metavar, str) else " ".join(action.metavar)
    if action.choices is not None:
        return ""  # the choices column says it
    return action.dest.upper() if action.option_strings else action.dest


def _default(action: argparse.Action) -> str:
    d = action.default
    if d == argparse.SUPPRESS:
        return "—"
    if action.nargs == 0:  # a switch
        return "off" if d in (False, None) else _code(d)
    if d is None:
        return "—"
    if isinstance(d, (list, tuple)) and not d:
        return "—"
    return _code(d)


def _flags(action: argparse.Action) -> str:
    names = action.option_strings or [action.dest]
    return ", ".join(_code(n) for n in names)


def argument_table(parser: argparse.ArgumentParser) -> str:
    rows = ["| argument | value | default | choices | description |", "|---|---|---|---|---|"]
    for a in arguments(parser):
        choices = ", ".join(_code(c) for c in a.choices) if a.choices is not None else ""
        desc = help_text(parser, a)
        extra = []
        if isinstance(a, argparse._AppendAction) and "repeatable" not in desc:
            extra.append("repeatable")
        if a.required:
            extra.append("required")
        if extra:
            desc = f"{desc} ({', '.join(extra)})" if desc else ", ".join(extra)
        metavar = _metavar(a)
        rows.append(
            f"| {_flags(a)} | {_code(metavar) if metavar else ''} | {_default(a)} | {choices} "
            f"| {_cell(desc)} |"
        )
    return "\n".join(rows)


def render_reference(parser: argparse.ArgumentParser | None = None) -> str:
    """The Markdown of every subcommand of ``parser`` (default: the ``mas-envs`` parser)."""
    parser = build_parser() if parser is None else parser
    parser.formatter_class = functools.partial(argparse.HelpFormatter, width=WIDTH)
    out = [f"```text\n{usage(parser)}\n```", ""]
    if parser.description:
        out += [_cell(parser.description), ""]
    if arguments(parser):
        out += ["Options of `" + parser.prog + "` itself (before the command):", "",
                argument_table(parser), ""]  # fmt: skip
    out += ["| command | what it does |", "|---|---|"]
    subs = subcommands(parser)
    for name, help_, _ in subs:
        out.append(f"| [`{name}`](#{parser.prog.replace(' ', '-')}-{name}) | {_cell(help_)} |")
    out.append("")
    for _name, help_, sub in subs:
        sub.formatter_class = functools.partial(argparse.HelpFormatter, width=WIDTH)
        out += [f"## `{sub.prog}` {{ #{sub.prog.replace(' ', '-')} }}", ""]
        if help_:
            out += [_cell(help_[:1].upper() + help_[1:]) + ".", ""]
        if sub.description:
            out += [sub.description.strip(), ""]
        out += [f"```text\n{usage(sub)}\n```", ""]
        if arguments(sub):
            out += [argument_table(sub), ""]
        else:
            out += ["No arguments.", ""]
        if sub.epilog:
            out += [sub.epilog.strip(), ""]
    return "\n".join(out).rstrip() + "\n"


# ---------------------------------------------------------------------- mkdocs hook
def on_page_markdown(markdown: str, page, config, files, **kwargs) -> str:
    if page.file.src_uri != PAGE:
        return markdown
    if MARKER not in markdown:
        from mkdocs.exceptions import PluginError

        raise PluginError(f"cli_reference hook: {PAGE} has no {MARKER} marker to replace")
    return markdown.replace(MARKER, render_reference())
