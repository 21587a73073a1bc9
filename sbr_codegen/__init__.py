"""sbr-codegen: derive, generate and simulate a rider-carrying self-balancing robot.

The names a user needs load lazily from :mod:`sbr_codegen.runtime` (importing this package
loads nothing)::

    import sbr_codegen as sbr
    run = sbr.simulate(sbr.load_case(1), "ESMC")

Rooms, in the order the work flows (each imports only those before it):
``derivation`` (SymPy, the math once; the top-level ``derivation/`` folder) -> ``codegen``
(CasADi C into ``generated/``) -> ``runtime`` (NumPy + ctypes over the compiled code, never
SymPy) -> ``baselines`` and ``bench`` -> ``studies`` (compute typed results) -> ``report``
(figures, files, markdown) -> ``cli``.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: The public names, each served by :mod:`sbr_codegen.runtime`.
__all__ = ["Run", "Scenario", "compiled", "linearize", "load", "load_case", "nonlinear_system",
           "ode", "simulate", "simulate_batch"]


def __getattr__(name: str):
    if name in __all__:
        return getattr(importlib.import_module("sbr_codegen.runtime"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
