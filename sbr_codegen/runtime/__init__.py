"""The runtime: NumPy + ctypes over the compiled generated code, never SymPy.

``build`` (compile the library), ``manifest`` (names and orders), ``compiled`` (the NumPy
face of every generated function, single points or batches), ``scenario`` (TOML settings;
``textfile`` reads them as text), ``limits`` (work estimates), ``controllers`` (the
selectable ones), ``lqr`` (LQR design, ELQR gain table), ``signals``, ``plants`` (the true
plant of a run: a generated model or the MuJoCo twin), ``sim`` (compiled closed-loop
rollouts), ``metrics``, and the faces for other tools:
``scipy_face`` (``ode``: a solve_ivp right-hand side) and ``control_face`` (``linearize``,
``nonlinear_system``: python-control systems). The names below load lazily, so importing
the package builds nothing::

    from sbr_codegen.runtime import load_case, simulate
    run = simulate(load_case(1), "ESMC")
"""

from __future__ import annotations

import importlib

_MODULES = ("compiled", "control_face", "controllers", "limits", "lqr", "metrics", "scenario",
            "scipy_face", "signals", "sim", "textfile")
_NAMES = {"Scenario": "scenario", "ScenarioError": "scenario", "load": "scenario",
          "load_case": "scenario", "Run": "sim",
          "simulate": "sim", "simulate_batch": "sim", "ode": "scipy_face",
          "linearize": "control_face", "nonlinear_system": "control_face"}
__all__ = sorted((*_MODULES, *_NAMES))


def __getattr__(name: str):
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
