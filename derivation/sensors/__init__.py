"""Sensor sets as SymPy expressions: one file per set, each defining ``sensors() -> SensorSet``.

A sensor set is what the estimator measures: named channels, each with its unit and its
measurement expression z = h(xa, u, p) in the symbols of ``derivation/symbols.py`` (the
state ``STATE``, the EKF's estimated parameters ``ESTIMATED``, the input ``INPUT``, the
parameters ``PARAMS``). ``make regenerate`` records every set found here in
``generated/manifest.json`` (channels, units, the generated EKF update that reads them),
and the runtime's sensor registry (:mod:`sbr_codegen.runtime.sensors`) is read off that.
The paper's set is ``full_state`` (y = x: every state measured); a robot's is gyro,
accelerometer and wheel encoders.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

import sympy as sp

from sbr_codegen.derivation import symbols as S


@dataclass(frozen=True)
class Channel:
    """One measured channel: its name, its unit and its expression h(xa, u, p)."""

    name: str
    unit: str
    h: sp.Expr


@dataclass(frozen=True)
class SensorSet:
    """A set of channels, measured together every controller period."""

    channels: tuple[Channel, ...]

    def __post_init__(self):
        names = [c.name for c in self.channels]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"a sensor set needs distinct channel names, got {names}")
        known = set(S.STATE) | set(S.ESTIMATED) | set(S.INPUT) | set(S.PARAMS)
        for c in self.channels:
            extra = sorted(s.name for s in c.h.free_symbols - known)
            if extra:
                raise ValueError(f"channel {c.name}: h uses {', '.join(extra)}, outside "
                                 "the state, the estimates, the input and the parameters")

    @property
    def selected_states(self) -> tuple[int, ...] | None:
        """The state indices the channels read when each channel is one state (a selection
        H of the identity's rows: the EKF's cheap case), else None."""
        rows = [S.STATE.index(c.h) if c.h in S.STATE else None for c in self.channels]
        return None if None in rows else tuple(rows)


def names() -> list[str]:
    """The sensor-set modules of this package, sorted (the file names without .py)."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def sets() -> dict[str, SensorSet]:
    """Every sensor set of this package by name (each module's ``sensors()``)."""
    return {n: importlib.import_module(f"{__name__}.{n}").sensors() for n in names()}
