"""The schema of a JSON output, read off a real output of the command: every key path with
its JSON types and an example value, maps (keyed by case, controller, claim, setting,
metric) collapsed into one placeholder, and the descriptions the code itself gives for
its keys (the labels of the metrics of Tables 1-7, the open settings of the calibration).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from sbr_codegen.runtime.comparison import COMPARISON_ROWS
from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.studies.calibration.open_settings import OPEN_SETTINGS
from sbr_codegen.studies.reproduce.table7 import METRICS

_CLAIM = re.compile(r"^\d+\.\w+$")
_NUMBER = re.compile(r"^-?\d+(\.\d+)?$")


def descriptions() -> dict[str, str]:
    """Key -> what it is, as the code labels it (metrics of Tables 1-7, open settings).

    Returns
    -------
    dict of str to str
        Descriptions by key name.
    """
    out = {k: f"{label} [{unit}]" for k, label, unit in COMPARISON_ROWS}
    out.update({k: label for k, label in METRICS})
    out.update({s.name: f"{s.doc} [{s.unit or '1'}]" for s in OPEN_SETTINGS})
    out["null_reasons"] = "why each metric that is null is null (metric -> reason)"
    return out


def _placeholder(parent: str, key: str, keys: list[str]) -> str:
    """The name ``key`` of a dict under ``parent`` is shown as: a placeholder where the
    dict's keys are data (cases, controllers, claims, settings, metrics), else itself."""
    if parent == "null_reasons":
        return "<metric>"
    if parent == "verdicts" or (_CLAIM.match(key) and all(_CLAIM.match(k) for k in keys)):
        return "<claim>"
    if _NUMBER.match(key) and all(_NUMBER.match(k) for k in keys):
        return "<case>" if parent == "cases" else "<number>"
    if key in REGISTRY:
        return "<controller>"
    settings = {s.name for s in OPEN_SETTINGS}
    if key in settings and len(keys) > 2 and all(k in settings for k in keys):
        return "<setting>"
    return key


def _kind(v: object) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "number"
    if isinstance(v, str):
        return "string"
    return "array" if isinstance(v, list) else "object"


@dataclass
class Node:
    """What one key path holds across every instance seen."""

    kinds: set[str] = field(default_factory=set)
    example: object = None
    children: dict[str, Node] = field(default_factory=dict)


def _visit(node: Node, value: object, parent: str) -> None:
    node.kinds.add(_kind(value))
    if isinstance(value, dict):
        keys = list(value)
        for k, v in value.items():
            _visit(node.children.setdefault(_placeholder(parent, k, keys), Node()), v, k)
    elif isinstance(value, list):
        for v in value:
            if isinstance(v, dict | list):
                _visit(node.children.setdefault("[]", Node()), v, parent)
        if node.example is None and value and not isinstance(value[0], dict | list):
            node.example = value[:4] + (["..."] if len(value) > 4 else [])
    elif node.example is None and value is not None:
        node.example = value


def schema(data: object) -> Node:
    """The schema tree of one JSON document.

    Parameters
    ----------
    data : object
        The parsed document.

    Returns
    -------
    Node
        Its root.
    """
    root = Node()
    _visit(root, data, "")
    return root


def _shown(v: object) -> str:
    if v is None:
        return ""
    text = json.dumps(v, ensure_ascii=False)
    text = text if len(text) <= 28 else text[:25] + "..."
    return f"`{text}`".replace("|", "\\|")


def render(path: Path) -> str:
    """The schema of a JSON file as a Markdown table of key paths.

    Parameters
    ----------
    path : Path
        A JSON output of the project (summary.json, calibration.json, ...).

    Returns
    -------
    str
        Markdown.
    """
    about = descriptions()
    rows = ["| key | type | what it is | example |", "|---|---|---|---|"]

    def walk(node: Node, prefix: str) -> None:
        for name, child in node.children.items():
            key = f"{prefix}.{name}" if prefix and name != "[]" else f"{prefix}{name}"
            kinds = " or ".join(sorted(child.kinds))
            what = about.get(name, "")
            rows.append(f"| `{key}` | {kinds} | {what} | {_shown(child.example)} |")
            walk(child, key)

    walk(schema(json.loads(Path(path).read_text(encoding="utf-8"))), "")
    return "\n".join(rows) + "\n"
