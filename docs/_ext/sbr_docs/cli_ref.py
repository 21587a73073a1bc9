"""The command-line reference, read off the argparse parsers of :mod:`sbr_codegen.cli`.

Each subcommand's usage line, its one-line help and every option (flags, value, default,
help) come from the parser the command itself uses, so the page cannot drift from it.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from sbr_codegen import cli

WIDTH = "88"  # columns of the usage lines (argparse reads $COLUMNS)


def _cell(text: object) -> str:
    """``text`` as one Markdown table cell (pipes escaped, no line breaks)."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:] + "."


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _value(action: argparse.Action) -> str:
    """What an option takes: nothing (a flag), its choices, its metavar or its type."""
    if action.nargs == 0:
        return ""
    if action.choices:
        return " \\| ".join(f"`{c}`" for c in action.choices)
    return f"`{action.metavar or action.dest.upper()}`"  # as the usage line names it


def _default(action: argparse.Action, per_core: bool) -> str:
    """The default, unless there is none or the help already says it; ``per_core``: it is
    the building machine's core count (not this page's to state as a number)."""
    if action.nargs == 0 or action.default in (None, argparse.SUPPRESS) \
            or "default" in (action.help or ""):
        return ""
    if per_core:
        return "one per core"
    d = action.default
    if isinstance(d, list) and d and all(isinstance(v, int) for v in d):
        return f"`{','.join(map(str, d))}`"
    return f"`{d}`" if not isinstance(d, Path) else f"`{d.as_posix()}`"


def options_table(parser: argparse.ArgumentParser, other: argparse.ArgumentParser
                  ) -> list[str]:
    """The Markdown table of a parser's options (help and subcommand actions left out);
    ``other`` is the same parser built with another core count."""
    rows = ["| option | value | default | what it does |", "|---|---|---|---|"]
    for a, b in zip(parser._actions, other._actions, strict=True):
        if isinstance(a, argparse._HelpAction | argparse._SubParsersAction):
            continue
        flags = ", ".join(f"`{f}`" for f in a.option_strings) or f"`{a.dest}`"
        default = _default(a, per_core=a.default != b.default)
        rows.append(f"| {flags} | {_value(a)} | {default} | {_cell(a.help or '')} |")
    return rows


def _parsers() -> tuple[argparse.ArgumentParser, argparse.ArgumentParser]:
    """The command's parser, and the same built as if the machine had another core count
    (the defaults that differ are per core)."""
    parser = cli.build_parser()
    count = os.cpu_count
    os.cpu_count = lambda: 997
    try:
        return parser, cli.build_parser()
    finally:
        os.cpu_count = count


def render() -> str:
    """The whole page body (Markdown): the global options, then one section a command."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        parser, other = _parsers()
        out = ["## Global options", "", "```text", parser.format_usage().strip(), "```", "",
               *options_table(parser, other), ""]
        others = _subcommands(other)
        for name, sub in _subcommands(parser).items():
            out += [f"## `{cli.PROG} {name}`", "", f"{_sentence(cli.COMMANDS[name])}", "",
                    "```text", sub.format_usage().strip(), "```", "",
                    *options_table(sub, others[name]), ""]
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
    return "\n".join(out)
