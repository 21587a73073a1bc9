"""Reading scenario files and laying them over each other: ``defaults.toml``, an optional
overlay of it (``--defaults FILE``, e.g. a calibration's ``calibrated.toml``), then a case or
scenario file. Each layer is validated key by key as it is merged (a later layer wins; a
passed-through section such as ``[paper]`` is replaced whole). The case files are discovered
in the package's ``scenarios/`` folder (``case<N>.toml``), never listed by hand.
"""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.scenario.rules import ScenarioError, fail
from sbr_codegen.runtime.scenario.sections import (
    EKF_DIAGONALS,
    PASSTHROUGH,
    SECTIONS,
    checked,
)
from sbr_codegen.runtime.textfile import TextError, name, read_toml

_FOLDER = "sbr_codegen.runtime.scenarios"
_CASE_FILE = re.compile(r"case([1-9][0-9]*)\.toml")


def read(path: Path | Any) -> dict:
    """A TOML file's tables.

    Parameters
    ----------
    path : path-like or importlib resource
        The file.

    Returns
    -------
    dict
        Its tables (the text checked first; ScenarioError, one line, if it is not a TOML
        file).
    """
    try:
        return read_toml(path)
    except TextError as exc:
        raise ScenarioError(str(exc)) from None


def _gains(fname: str, table: Any) -> dict[str, dict[str, float]]:
    if not isinstance(table, dict):
        fail(fname, "gains", table, "a table of controllers ([gains.ESMC], [gains.SMC], ...)")
    out: dict[str, dict[str, float]] = {}
    settable = [c for c, k in REGISTRY.items() if not k.designed]
    for ctrl, g in table.items():
        if ctrl not in settable:
            raise ScenarioError(f"{fname}: unknown key gains.{name(ctrl)}; "
                                f"known keys: {', '.join(settable)}")
        if not isinstance(g, dict):
            fail(fname, f"gains.{ctrl}", g,
                 f"a table of the gains {', '.join(REGISTRY[ctrl].gain_names)} ([gains.{ctrl}])")
        out[ctrl] = {k: checked(fname, f"gains.{ctrl}", k, v) for k, v in g.items()}
    return out


def merge(fname: str, base: dict, over: dict) -> dict:
    """``base`` updated with the validated sections of ``over``.

    Parameters
    ----------
    fname : str
        The file ``over`` comes from, for refusals.
    base : dict
        The layers merged so far.
    over : dict
        The next layer's tables.

    Returns
    -------
    dict
        A new merge (a later layer wins; a passed-through section is replaced whole).
    """
    out = {k: {c: dict(g) for c, g in v.items()} if k == "gains" else dict(v)
           for k, v in base.items()}
    for section, table in over.items():
        if section == "gains":
            for ctrl, g in _gains(fname, table).items():
                out.setdefault("gains", {}).setdefault(ctrl, {}).update(g)
            continue
        if section not in SECTIONS and section not in PASSTHROUGH:
            known = ", ".join([*SECTIONS, *PASSTHROUGH, "gains"])
            raise ScenarioError(f"{fname}: unknown section [{name(section)}]; known: {known}")
        if not isinstance(table, dict):
            raise ScenarioError(f"{fname}: [{section}] must be a table")
        values = {k: checked(fname, section, k, v) for k, v in table.items()}
        if section == "ekf":  # a diagonal and a full matrix name the same setting
            for k in [k for k in values if k in EKF_DIAGONALS]:
                values[EKF_DIAGONALS[k][0]] = np.diag(values.pop(k))
        if section in PASSTHROUGH:
            out[section] = values
        else:
            out.setdefault(section, {}).update(values)
    return out


def defaults_path() -> Any:
    """The shared defaults file (every setting the paper leaves open, with its reason).

    Returns
    -------
    importlib.resources.abc.Traversable
        ``sbr_codegen/runtime/scenarios/defaults.toml``.
    """
    return resources.files(_FOLDER) / "defaults.toml"


def case_path(n: int) -> Any:
    """The file of case ``n``.

    Parameters
    ----------
    n : int
        The case number.

    Returns
    -------
    importlib.resources.abc.Traversable
        ``case<n>.toml`` of the package (it may not exist).
    """
    return resources.files(_FOLDER) / f"case{n}.toml"


def case_numbers() -> tuple[int, ...]:
    """The case files shipped with the package, by number.

    Returns
    -------
    tuple of int
        The numbers, sorted (the paper's: 1-7).
    """
    found = (_CASE_FILE.fullmatch(p.name) for p in resources.files(_FOLDER).iterdir())
    return tuple(sorted(int(m.group(1)) for m in found if m))


def read_defaults(overlay: Path | None = None) -> dict:
    """defaults.toml, validated, with an optional overlay file merged over it under the same
    rules.

    Parameters
    ----------
    overlay : Path, optional
        An overlay (e.g. ``calibrated.toml``); it may set only the sections of
        defaults.toml.

    Returns
    -------
    dict
        The merged tables.
    """
    data = merge("defaults.toml", {}, read(defaults_path()))
    if overlay is None:
        return data
    over = read(overlay)
    fname = name(getattr(overlay, "name", str(overlay)))
    for section in over:
        if section not in data:
            raise ScenarioError(f"{fname}: [{section}] is not a section of defaults.toml; "
                                f"an overlay may set {', '.join(data)}")
    return merge(fname, data, over)
