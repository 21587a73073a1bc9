"""Files as arguments: a scenario (a path, or one shipped with the package by name), a
file to write."""

from __future__ import annotations

import argparse
from pathlib import Path

from sbr_codegen.cli.args import UsageError, out_folder
from sbr_codegen.runtime import scenario
from sbr_codegen.runtime.textfile import show


def scenario_file(text: str) -> Path:
    """A scenario file: a path, or the name of one shipped with the package (``slope5``:
    ``runtime/scenarios/slope5.toml``) when no such path exists."""
    path = Path(text)
    try:
        if path.exists() or path.name != text or path.suffix or text.startswith("case"):
            return path
        shipped = Path(str(scenario.case_path(1))).with_name(f"{text}.toml")
        return shipped if shipped.is_file() else path
    except (OSError, ValueError) as exc:  # e.g. a name too long, a NUL byte
        raise argparse.ArgumentTypeError(
            f"{show(text)}: not a usable file name ({getattr(exc, 'strerror', None) or exc})"
        ) from None


def writable_file(path: Path, option: str) -> Path:
    """A file that can be written: not a folder, in a folder that exists and is writable.

    Parameters
    ----------
    path : Path
        The file.
    option : str
        The option that names it, for the refusal.

    Returns
    -------
    Path
        The same path (UsageError otherwise).
    """
    shown = show(str(path))
    if path.is_dir():
        raise UsageError(f"{option} {shown} is a folder")
    out_folder(path.parent if str(path.parent) else Path("."), option)
    if not path.parent.is_dir():
        raise UsageError(f"{option} {shown}: {show(str(path.parent))} is not a folder")
    return path
