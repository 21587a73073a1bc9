"""Control laws as SymPy expressions: one file per law, each defining ``law() -> ControlLaw``.

A law is written in the symbols of ``derivation/symbols.py`` -- the (measured) state
``STATE``, the reference ``REFERENCE``, the parameters ``PARAMS`` (the controller's p_hat:
the nominal rider, or the EKF's estimate) -- and its own gain symbols. ``make regenerate``
emits every law found here as ``<prefix>_<file name>`` with one signature::

    <prefix>_<law>(x, ref, p_hat, gains) -> (v_theta, v_delta, diag_0, diag_1, v_l, v_r)

two named diagnostics (SMC: its sliding surfaces) and the wheel voltages of Eqs 50-51, so
the compiled rollout runs any of them through one function pointer. A scenario selects a
law by its name in capitals (``pd.py`` -> ``PD``); a law whose voltages depend on the rider
(M_R, L_r), or whose gains are designed, also gets an ``E`` variant that uses the EKF's
estimate (``ESMC``, ``ELQR``).
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

import sympy as sp

#: How a law's gains are set: from the scenario's [gains.NAME] table, or designed.
DESIGNS = ("set", "lqr")


@dataclass(frozen=True)
class ControlLaw:
    """A control law: the two voltages, two named diagnostics and the ordered gains.

    ``design = "lqr"``: the gains are a state-feedback matrix K (row-major, inputs by
    states), designed from the linearisation and the scenario's [lqr] weights, not set.
    """

    v_theta: sp.Expr
    v_delta: sp.Expr
    diagnostics: tuple[tuple[str, sp.Expr], tuple[str, sp.Expr]]
    gains: tuple[sp.Symbol, ...]
    design: str = "set"

    def __post_init__(self):
        if self.design not in DESIGNS:
            raise ValueError(f"design {self.design!r} is not one of {', '.join(DESIGNS)}")
        if len(self.diagnostics) != 2:
            raise ValueError("a control law has exactly two diagnostics")


def names() -> list[str]:
    """The law modules of this package, sorted (the file names without .py)."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def laws() -> dict[str, ControlLaw]:
    """Every law of this package by name (each module's ``law()``)."""
    return {n: importlib.import_module(f"{__name__}.{n}").law() for n in names()}
