"""Scenario files as arguments: a path, or a scenario shipped with the package by name."""

from __future__ import annotations

from pathlib import Path

from sbr_codegen.runtime import scenario


def scenario_file(text: str) -> Path:
    """A scenario file: a path, or the name of one shipped with the package (``slope5``:
    ``runtime/scenarios/slope5.toml``) when no such path exists."""
    path = Path(text)
    if path.exists() or path.name != text or path.suffix or text.startswith("case"):
        return path
    shipped = Path(str(scenario.case_path(1))).with_name(f"{text}.toml")
    return shipped if shipped.is_file() else path
