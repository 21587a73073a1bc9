"""The scenario reference: every section and key, read off the section dataclasses of
:mod:`sbr_codegen.runtime.scenario.sections` (the rule of each key: its kind and what is
allowed), with the defaults and their reasons read from ``defaults.toml`` itself (its
values and its comments: the reason of a value is the comment beside it and the comment
block above its group of keys).
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.scenario import defaults_path, sections

_SECTION = re.compile(r"^\[([A-Za-z0-9_.]+)\]\s*(?:#\s?(.*))?$")
_KEY = re.compile(r"^([A-Za-z0-9_]+)\s*=\s*(.*)$")


@dataclass
class Group:
    """Keys of defaults.toml under one comment block (or none): the block, then each key
    with its inline comment."""

    block: str
    keys: dict[str, str]


@dataclass
class Commented:
    """defaults.toml read for its comments: the file's head comment and, per section, its
    groups of keys."""

    head: str
    sections: dict[str, list[Group]]

    def reason(self, section: str, key: str) -> tuple[str, str]:
        """(the block above the key's group, the key's inline comment), "" where none."""
        for group in self.sections.get(section, []):
            if key in group.keys:
                return group.block, group.keys[key]
        return "", ""


def _inline(value_and_comment: str) -> str:
    """The comment after a TOML value on its line ("" if none); '#' inside strings kept."""
    quote = None
    for i, ch in enumerate(value_and_comment):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return value_and_comment[i + 1:].strip()
    return ""


def read_comments(text: str) -> Commented:
    """Comment blocks and inline comments of a TOML file of one-line keys (defaults.toml).

    Parameters
    ----------
    text : str
        The file's text.

    Returns
    -------
    Commented
        Its head comment and, per section, the groups of keys under each comment block.
    """
    head: list[str] = []
    out: dict[str, list[Group]] = {}
    section, block, group = None, [], None
    for raw in text.splitlines():
        line = raw.strip()
        if not line:
            if section is None and block:
                head, block = head + block, []
            group = None
            continue
        if line.startswith("#"):
            block.append(line.lstrip("#").strip())
            group = None
            continue
        m = _SECTION.match(line)
        if m:
            if section is None:
                head, block = head + block, []
            section, group = m.group(1), None
            out.setdefault(section, [])
            continue
        m = _KEY.match(line)
        if m and section is not None:
            if group is None or block:
                group = Group(" ".join(block), {})
                out[section].append(group)
                block = []
            group.keys[m.group(1)] = _inline(m.group(2))
    return Commented(" ".join(head), out)


def _cell(text: object) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _shown(value: object) -> str:
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, list):
        return "`[" + ", ".join(f'"{v}"' if isinstance(v, str) else f"{v:g}" for v in value) + "]`"
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"`{value:g}`" if isinstance(value, float) else f"`{value}`"


def myst(text: str) -> str:
    """reST roles of a docstring (``:mod:`x```) as MyST roles (``{mod}`x```).

    Parameters
    ----------
    text : str
        Docstring text.

    Returns
    -------
    str
        The same text for a Markdown page.
    """
    return re.sub(r":([a-z]+(?::[a-z]+)?):`", r"{\1}`", text)


def _doc(cls: type) -> str:
    """A section dataclass's docstring, without its leading ``[name]:``, as one paragraph
    ("" for a dataclass made by make_dataclass, whose docstring is only its signature)."""
    text = " ".join((cls.__doc__ or "").split())
    if text.startswith(f"{cls.__name__}("):
        return ""
    text = re.sub(r"^\[[a-z_.<>]+\]:\s*", "", text)
    return myst(text[:1].upper() + text[1:])


def _table(section: str, keys: list[str], values: dict, commented: Commented) -> list[str]:
    rules = sections.rules(section)
    rows = ["| key | allowed | default | reason |", "|---|---|---|---|"]
    for k in keys:
        inline = commented.reason(section, k)[1]
        default = _shown(values[k]) if k in values else "—"
        rows.append(f"| `{k}` | {_cell(rules[k].allowed)} | {default} | {_cell(inline)} |")
    return rows


def render(path: Path | None = None) -> str:
    """The page body (Markdown): one section a scenario section, its keys in the order of
    defaults.toml (then those it does not set), each comment block above its keys.

    Parameters
    ----------
    path : Path, optional
        The defaults file (default: the package's ``defaults.toml``).

    Returns
    -------
    str
        Markdown.
    """
    text = Path(path or defaults_path()).read_text(encoding="utf-8")
    values, commented = tomllib.loads(text), read_comments(text)
    out = [commented.head, ""]
    for name, cls in sections.SECTIONS.items():
        out += [f"## `[{name}]`", "", _doc(cls), ""]
        given = values.get(name, {})
        done: list[str] = []
        for group in commented.sections.get(name, []):
            keys = [k for k in group.keys if k in sections.rules(name)]
            if group.block:
                out += [group.block, ""]
            out += [*_table(name, keys, given, commented), ""]
            done += keys
        rest = [k for k in sections.rules(name) if k not in done]
        if rest:
            out += ["Not set in `defaults.toml` (a case or scenario file may set them):", "",
                    *_table(name, rest, given, commented), ""]
    out += ["## `[gains.<controller>]`", "",
            f"One table a controller whose gains are set ({_cell(sections.GAIN_RULE.allowed)} "
            "each); a designed controller (LQR, ELQR) takes none.", "",
            "| controller | law | gains | uses the EKF's estimate |", "|---|---|---|---|"]
    for c in REGISTRY.values():
        gains = "designed" if c.designed else ", ".join(f"`{g}`" for g in c.gain_names)
        out.append(f"| `{c.name}` | `{c.function}` | {gains} | {'yes' if c.estimated else 'no'} |")
    for name, rule in sections.PASSTHROUGH.items():
        out += ["", f"## `[{name}]`", "",
                "Passed through as data, not a setting: what the article reports for the case "
                f"(any key; each value {_cell(rule.allowed)}), read by the studies."]
    return "\n".join(out) + "\n"


def settable_keys() -> dict[str, list[str]]:
    """Every key the page must list, per section (for the tests).

    Returns
    -------
    dict of str to list of str
        Section -> its keys (their rules' order).
    """
    return {s: list(sections.rules(s)) for s in sections.SECTIONS}

