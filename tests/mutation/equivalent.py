"""The list of surviving mutants that no test can kill (``equivalent.md``), read back.

An entry names a module (the ``## path`` heading above it), a function and what the
mutant removes and adds, each as a fragment of the source lines::

    - `settling_time`: `dtype=float` → `dtype=None` — why no input can tell them apart

A survivor is explained by an entry of its module and function whose fragments occur in
the lines the mutant removes and adds and contain what it changes there (the removed and
added text without their common start and end): ``dtype=float`` → ``dtype=None`` covers
that change only, not another mutant of the same line. An empty fragment stands for a
deletion. Every other survivor is reported as unexplained.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

FILE = Path(__file__).with_name("equivalent.md")
_HEADING = re.compile(r"^## `?(?P<module>[\w/]+\.py)`?\s*$")
_ENTRY = re.compile(r"^- `(?P<function>[\w.]+)`: `(?P<old>[^`]*)` → `(?P<new>[^`]*)`"
                    r"\s+—\s+(?P<reason>\S.*)$")


@dataclass(frozen=True)
class Entry:
    module: str
    function: str
    old: str
    new: str
    reason: str


def load(path: Path = FILE) -> list[Entry]:
    """Every entry of ``path`` (ValueError naming the line for a malformed bullet)."""
    entries, module = [], None
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if m := _HEADING.match(line):
            module = m.group("module")
        elif line.startswith("- `"):
            m = _ENTRY.match(line)
            if m is None or module is None:
                raise ValueError(f"{path.name}:{number}: not an entry under a module heading:"
                                 f" {line[:80]}")
            entries.append(Entry(module, m.group("function"), m.group("old"), m.group("new"),
                                 m.group("reason")))
    return entries


def changed(removed: str, added: str) -> tuple[str, str]:
    """What a mutant changes: ``removed`` and ``added`` without their common start and end."""
    start = 0
    while start < min(len(removed), len(added)) and removed[start] == added[start]:
        start += 1
    end = 0
    while end < min(len(removed), len(added)) - start and removed[-1 - end] == added[-1 - end]:
        end += 1
    return removed[start:len(removed) - end], added[start:len(added) - end]


def explain(entries: list[Entry], module: str, function: str, removed: str,
            added: str) -> str | None:
    """The reason of the first entry that covers this survivor, else None."""
    old, new = changed(removed, added)
    for e in entries:
        if ((e.module, e.function) == (module, function) and e.old in removed
                and e.new in added and old in e.old and new in e.new):
            return e.reason
    return None
