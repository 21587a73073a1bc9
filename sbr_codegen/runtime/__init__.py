"""The runtime: NumPy + ctypes over the compiled generated code, never SymPy or CasADi.

What a user needs, importable from here (and from ``sbr_codegen``)::

    from sbr_codegen.runtime import load_case, simulate
    run = simulate(load_case(1), "ESMC")          # a Run: states, voltages, estimates

- scenarios: :func:`~sbr_codegen.runtime.scenario.load`,
  :func:`~sbr_codegen.runtime.scenario.load_case` (a validated
  :class:`~sbr_codegen.runtime.scenario.Scenario`);
- closed loops: :func:`~sbr_codegen.runtime.sim.simulate` (one run, a
  :class:`~sbr_codegen.runtime.run.Run`), :func:`~sbr_codegen.runtime.sim.simulate_batch`
  (many runs' summaries on threads in C);
- the generated functions: :mod:`~sbr_codegen.runtime.compiled` (single points or batches);
- faces for other tools: :func:`~sbr_codegen.runtime.scipy_face.ode` (a solve_ivp
  right-hand side), :func:`~sbr_codegen.runtime.control_face.linearize` and
  :func:`~sbr_codegen.runtime.control_face.nonlinear_system` (python-control systems).

The modules: ``build`` (compile the library), ``manifest`` (names and orders), ``compiled``,
``scenario`` (rules, sections, overlays), ``textfile`` (text input), ``limits`` (work
estimates), ``controllers`` (the controller registry), ``plants`` (what the loop drives),
``sensors`` (what the EKF measures), ``sensing`` (a sensor set's readings in the loop),
``lqr`` (LQR design, ELQR gain table), ``signals``, ``sim``, ``run`` (one run's result),
``metrics`` (of one run), ``comparison`` (ESMC against SMC), ``scipy_face`` and
``control_face``. Everything loads lazily, so importing the package builds and loads nothing.
"""

from __future__ import annotations

import importlib

_MODULES = ("build", "comparison", "compiled", "control_face", "controllers", "limits", "lqr",
            "manifest", "metrics", "plants", "run", "scenario", "scipy_face", "sensing",
            "sensors", "signals", "sim", "textfile")
_NAMES = {"Scenario": "scenario", "ScenarioError": "scenario", "load": "scenario",
          "load_case": "scenario", "Run": "run", "simulate": "sim", "simulate_batch": "sim",
          "ode": "scipy_face", "linearize": "control_face", "nonlinear_system": "control_face"}
__all__ = sorted((*_MODULES, *_NAMES))


def __getattr__(name: str):
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
