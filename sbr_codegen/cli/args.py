"""Argument types shared by the subcommands: each turns a bad value into one line naming
the option, the value and what is allowed (argparse prefixes the option).

An option that sets a scenario key (``--duration``, ``--k-theta``, ``--controllers``, the
grid ends of ``--mr`` / ``--lr``) is validated by that key's rule in
:mod:`sbr_codegen.runtime.scenario`: one rule per setting, from a file or from here.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sbr_codegen import atomic
from sbr_codegen.runtime import scenario
from sbr_codegen.runtime.scenario import ScenarioError
from sbr_codegen.runtime.textfile import show

N_CASES = 7  # the paper's cases 1-7
MAX_THREADS = 64  # the C driver runs at most 64 threads


class UsageError(Exception):
    """Bad usage: reported as one line on stderr with exit status 2."""


def _number(text: str, kind: type) -> Any:
    """``kind(text)`` (int or float), or one line saying the text is not one."""
    try:
        return kind(text)
    except (ValueError, OverflowError):
        what = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"{show(text)} is not {what}") from None


def setting(section: str, key: str) -> Callable[[str], Any]:
    """An option that sets ``section.key`` (e.g. simulation.duration), checked by its rule
    (a list of names is given comma-separated: ESMC,SMC,LQR)."""
    kind = {"number": float, "integer": int, "text": str,
            "names": lambda t: [n.strip() for n in t.split(",")]}[scenario.rules(section)[key].kind]

    def parse(text: str) -> Any:
        try:
            return scenario.check_setting(section, key, _number(text, kind))
        except ScenarioError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = key  # argparse names the type in its messages
    return parse


def integer_in(low: int, high: int, what: str) -> Callable[[str], int]:
    """An integer ``low <= n <= high`` (a count of threads, workers, a case number)."""

    def parse(text: str) -> int:
        value = _number(text, int)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"{show(text)} is not allowed; expected {what}, an integer {low}-{high}")
        return value

    parse.__name__ = "integer"
    return parse


case_number = integer_in(1, N_CASES, "one of the paper's cases")
#: 'ESMC,SMC,LQR,ELQR' -> the controllers to run (simulation.controllers' rule).
controller_list = setting("simulation", "controllers")


def case_list(text: str) -> list[int]:
    """'1-7' or '1,4,7' -> case numbers (each 1-7, ranges ascending)."""
    bad = argparse.ArgumentTypeError(
        f"{show(text)} is not allowed; expected case numbers 1-{N_CASES}, e.g. 1-7 or 1,4,7")
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise bad from None
        if not 1 <= a <= b <= N_CASES:
            raise bad
        out.extend(range(a, b + 1))
    return out


@dataclass(frozen=True)
class Grid:
    """``start:stop:count`` of one sweep axis; nothing is allocated until :meth:`values`."""

    start: float
    stop: float
    count: int

    def values(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.count)


def grid(section: str, key: str) -> Callable[[str], Grid]:
    """'start:stop:count' over ``section.key``: both ends by that key's rule, start < stop
    (start = stop for a single point) and count >= 1."""
    end = setting(section, key)

    def parse(text: str) -> Grid:
        parts = text.split(":")
        if len(parts) != 3:
            raise argparse.ArgumentTypeError(
                f"{show(text)} is not allowed; expected start:stop:count, e.g. 0:250:26")
        a, b, n = end(parts[0]), end(parts[1]), _number(parts[2], int)
        if n < 1 or b < a or (a == b) != (n == 1):
            raise argparse.ArgumentTypeError(
                f"{show(text)} is not allowed; expected start < stop and count >= 2, or "
                "start = stop and count 1")
        return Grid(a, b, n)

    parse.__name__ = "grid"
    return parse


def out_folder(path: Path, option: str = "--out") -> Path:
    """An output folder that can be created (or exists as a folder and is writable)."""
    shown = show(str(path))
    try:
        if path.exists() and not path.is_dir():
            raise UsageError(f"{option} {shown} exists and is not a folder")
        base = atomic.existing_ancestor(path)
        if not base.is_dir():
            raise UsageError(f"{option} {shown}: {base} is not a folder")
        if not os.access(path if path.is_dir() else base, os.W_OK | os.X_OK):
            raise UsageError(f"{option} {shown}: cannot write in "
                             f"{path if path.is_dir() else base} (permission denied)")
    except (OSError, ValueError) as exc:  # e.g. a name too long, a NUL byte
        raise UsageError(f"{option} {shown}: not a usable folder "
                         f"({getattr(exc, 'strerror', None) or exc})") from None
    return path
