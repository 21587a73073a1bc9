"""Argument types shared by the subcommands: each turns a bad value into one
:class:`UsageError` line naming the option, the value and what is allowed."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np


class UsageError(Exception):
    """Bad usage: reported as one line on stderr with exit status 2."""


def _parsed(text: str, kind: type, what: str, ok: Callable[[float], bool], allowed: str):
    """``kind(text)`` if it is a number and ``ok``; else one line saying what is allowed."""
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if not (math.isfinite(value) and ok(value)):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; expected {allowed}")
    return value


def positive_seconds(text: str) -> float:
    """A duration > 0 s."""
    return _parsed(text, float, "a number of seconds", lambda v: v > 0, "a duration > 0 s")


def positive_number(text: str) -> float:
    """A finite number > 0."""
    return _parsed(text, float, "a number", lambda v: v > 0, "a number > 0")


def count(text: str) -> int:
    """An integer >= 1."""
    return _parsed(text, int, "an integer", lambda v: v >= 1, "an integer >= 1")


def case_number(text: str) -> int:
    """One of the paper's cases, 1-7."""
    value = count(text)
    if value > 7:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; expected a case number 1-7")
    return value


def case_list(text: str) -> list[int]:
    """'1-7' or '1,4,7' -> case numbers (each 1-7)."""
    out: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            out.extend(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not allowed; expected e.g. 1-7 or 1,4,7") from None
    if not out or any(not 1 <= n <= 7 for n in out):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; case numbers are 1-7")
    return out


def controller_list(text: str) -> tuple[str, ...]:
    """'ESMC,SMC,LQR,ELQR' -> the controller names (each known, none twice)."""
    from sbr_codegen.runtime.controllers import parse

    try:
        return parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def grid(low: float = 0.0) -> Callable[[str], np.ndarray]:
    """'start:stop:count' -> count points from start to stop inclusive (start >= low)."""

    def parse(text: str) -> np.ndarray:
        try:
            start, stop, n = text.split(":")
            a, b, k = float(start), float(stop), int(n)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed; expected start:stop:count, e.g. 0:250:26") from None
        if k < 1 or not (math.isfinite(a) and math.isfinite(b)) or a < low or b < a:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed; need {low:g} <= start <= stop and count >= 1")
        return np.linspace(a, b, k)

    parse.__name__ = "grid"  # argparse names the type in its messages
    return parse


def out_folder(path: Path) -> Path:
    """An output folder: refused if it exists and is not a folder."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {path} exists and is not a folder")
    return path


def add_series_arguments(p: argparse.ArgumentParser) -> None:
    """--csv and --compress: how the time series are written (timeseries.npz always)."""
    p.add_argument("--csv", action="store_true",
                   help="also write timeseries.csv (text: about 1 s per case)")
    p.add_argument("--compress", action="store_true",
                   help="zlib-compress timeseries.npz (a third of the size, seconds slower)")
