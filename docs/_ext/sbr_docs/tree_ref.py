"""Lists read off the tree itself: every module with the first sentence of its docstring
(by room), every test file with its docstring's first sentence, and the Makefile's targets
with the comment above each. Docstrings are read with :mod:`ast` (nothing is imported).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
#: The rooms in the order of the flow (tests/test_architecture.py's ORDER), with where
#: each lives.
ROOMS = (("derivation", "derivation"), ("codegen", "sbr_codegen/codegen"),
         ("runtime", "sbr_codegen/runtime"), ("baselines", "sbr_codegen/baselines"),
         ("bench", "sbr_codegen/bench"), ("studies", "sbr_codegen/studies"),
         ("report", "sbr_codegen/report"), ("cli", "sbr_codegen/cli"))


def first_sentence(text: str | None) -> str:
    """The first sentence of a docstring, on one line ("" if none).

    Parameters
    ----------
    text : str or None
        A docstring.

    Returns
    -------
    str
        Up to the first period followed by a space or the end of the first paragraph.
    """
    if not text:
        return ""
    para = " ".join(text.strip().split("\n\n")[0].split())
    m = re.search(r"(?<!\be\.g)(?<!\bi\.e)(?<!\.)\.(\s|$)", para)
    return para[:m.start() + 1] if m else para


def _docstring(path: Path) -> str | None:
    return ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _myst(text: str) -> str:
    """reST roles as inline code (``:func:`~a.b` `` -> ``a.b``): the table names, the API
    reference links."""
    return re.sub(r":[a-z]+(?::[a-z]+)?:`~?([^`]+)`", r"`\1`", text)


def modules() -> str:
    """Every module of the package by room, with its docstring's first sentence.

    Returns
    -------
    str
        Markdown: one table a room.
    """
    out = []
    for room, folder in ROOMS:
        out += [f"### `{room}` ({folder}/)", "", "| module | what it is |", "|---|---|"]
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT / folder)
            out.append(f"| `{rel.as_posix()}` | {_cell(_myst(first_sentence(_docstring(path))))} |")
        out.append("")
    top = sorted(p for p in (ROOT / "sbr_codegen").glob("*.py"))
    out += ["### Leaves and the package (sbr_codegen/)", "", "| module | what it is |",
            "|---|---|"]
    out += [f"| `{p.name}` | {_cell(_myst(first_sentence(_docstring(p))))} |" for p in top]
    return "\n".join(out) + "\n"


def tests() -> str:
    """Every test module with its docstring's first sentence.

    Returns
    -------
    str
        Markdown: one table.
    """
    out = ["| file | what it checks |", "|---|---|"]
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        out.append(f"| `{path.name}` | {_cell(_myst(first_sentence(_docstring(path))))} |")
    return "\n".join(out) + "\n"


def make_targets() -> str:
    """The Makefile's targets with the comment block above each.

    Returns
    -------
    str
        Markdown: one table.
    """
    out = ["| target | what it does |", "|---|---|"]
    comment: list[str] = []
    for line in (ROOT / "Makefile").read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            comment.append(line.lstrip("#").strip())
            continue
        m = re.match(r"^([a-z][a-z0-9-]*):(?!=)", line)
        if m and comment:
            out.append(f"| `make {m.group(1)}` | {_cell(' '.join(comment))} |")
        if not line.startswith("\t"):
            comment = []
    return "\n".join(out) + "\n"
