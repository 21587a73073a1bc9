"""The runtime: NumPy + ctypes over the compiled generated code, never SymPy.

``build`` (compile the library), ``manifest`` (names and orders), ``compiled`` (the NumPy
face of every generated function), ``scenario`` (TOML settings), ``controllers`` (the
selectable ones), ``lqr`` (LQR design, ELQR gain table), ``signals``, ``sim`` (compiled
closed-loop rollouts) and ``metrics``. The names below load lazily, so importing
the package builds nothing::

    from sbr_codegen.runtime import load_case, simulate
    run = simulate(load_case(1), "ESMC")
"""

from __future__ import annotations

import importlib

_MODULES = ("compiled", "controllers", "lqr", "metrics", "scenario", "signals", "sim")
_NAMES = {"Scenario": "scenario", "ScenarioError": "scenario", "load": "scenario",
          "load_case": "scenario", "CONTROLLERS": "scenario", "Run": "sim",
          "simulate": "sim", "simulate_batch": "sim"}
__all__ = sorted((*_MODULES, *_NAMES))


def __getattr__(name: str):
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
