"""NumPy face of the generated C library. Importing this module never runs SymPy.

The names, orders and nominal values come from ``generated/manifest.json``; the
functions are the compiled ``generated/<prefix>.c`` (built on first use if missing or
stale, :mod:`sbr_codegen.runtime.build`). Every function checks its argument shapes and
returns NumPy arrays::

    from sbr_codegen.runtime import compiled as g
    p = g.params(M_R=200.0, L_r=3.0)
    x_dot = g.dynamics(x, u, p, d)

Module-level functions are the paper's model; ``model("lagrangian")`` gives another.
"""

from __future__ import annotations

import ctypes
from functools import cache
from pathlib import Path

import numpy as np

from sbr_codegen.runtime.build import CompilerNotFound, ensure_built
from sbr_codegen.runtime.manifest import (
    DISTURBANCE_NAMES,
    ESTIMATED_INDEX,
    GAIN_NAMES,
    INPUT_NAMES,
    MANIFEST,
    NOMINAL,
    PARAM_NAMES,
    REFERENCE_NAMES,
    SIGNATURES,
    STATE_NAMES,
    params,
)

__all__ = ["STATE_NAMES", "INPUT_NAMES", "DISTURBANCE_NAMES", "PARAM_NAMES", "REFERENCE_NAMES",
           "GAIN_NAMES", "ESTIMATED_INDEX", "NOMINAL", "SIGNATURES", "params", "model",
           "runtime_library", "CompilerNotFound", "dynamics", "dynamics_jacobians", "rk4_step",
           "smc", "ekf_predict", "ekf_update", "geometry"]

_real_p = ctypes.POINTER(ctypes.c_double)
CASADI_INT = ctypes.c_longlong  # generated/<prefix>.h: #define casadi_int long long int


class GeneratedFunction:
    """One compiled function called through its C API (no CasADi in the call path).

    Arguments are shape-checked and passed as contiguous float64 buffers; outputs are
    fresh NumPy arrays (column vectors flattened, scalars as float).
    """

    def __init__(self, lib: ctypes.CDLL, full_name: str, name: str):
        self.name = name
        sig = SIGNATURES[name]
        self.args = [tuple(a) for a in sig["args"]]
        self.outs = [tuple(o) for o in sig["outs"]]
        self._fn = getattr(lib, full_name)
        self._fn.restype = ctypes.c_int
        sizes = [CASADI_INT() for _ in range(4)]
        getattr(lib, full_name + "_work")(*map(ctypes.byref, sizes))
        n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
        self._arg = (_real_p * max(n_arg, 1))()
        self._res = (_real_p * max(n_res, 1))()
        self._iw = (CASADI_INT * max(n_iw, 1))()
        self._w = (ctypes.c_double * max(n_w, 1))()

    def _check(self, values) -> list[np.ndarray]:
        if len(values) != len(self.args):
            raise TypeError(f"{self.name}() takes {len(self.args)} arguments "
                            f"({', '.join(a for a, _, _ in self.args)}), got {len(values)}")
        out = []
        for v, (arg, rows, cols) in zip(values, self.args, strict=True):
            a = np.asarray(v, dtype=float)
            if rows == cols == 1:
                ok = a.size == 1
            elif cols == 1:
                ok = a.shape in ((rows,), (rows, 1))
            else:
                ok = a.shape == (rows, cols)
            if not ok:
                want = f"({rows},)" if cols == 1 else f"({rows}, {cols})"
                raise ValueError(f"{self.name}: argument {arg!r} has shape {a.shape}, "
                                 f"expected {want}")
            out.append(np.asfortranarray(a.reshape(rows, cols)) if cols > 1
                       else np.ascontiguousarray(a.reshape(-1)))
        return out

    def __call__(self, *values):
        ins = self._check(values)
        outs = [np.empty((r, c), order="F") if c > 1 else np.empty(r) for _, r, c in self.outs]
        for k, a in enumerate(ins):
            self._arg[k] = a.ctypes.data_as(_real_p)
        for k, o in enumerate(outs):
            self._res[k] = o.ctypes.data_as(_real_p)
        if self._fn(self._arg, self._res, self._iw, self._w, 0) != 0:
            raise RuntimeError(f"{self.name}: generated function returned an error")
        outs = [float(o[0]) if r == c == 1 else o
                for o, (_, r, c) in zip(outs, self.outs, strict=True)]
        return outs[0] if len(outs) == 1 else tuple(outs)


class GeneratedModel:
    """All compiled functions of one model prefix."""

    def __init__(self, name: str):
        info = MANIFEST["models"].get(name)
        if info is None:
            raise ValueError(f"unknown model {name!r}; known: {', '.join(MANIFEST['models'])}")
        self.name, self.prefix = name, info["prefix"]
        self.library: Path = ensure_built()
        self._lib = runtime_library()
        for full in info["functions"]:
            short = full.removeprefix(self.prefix + "_")
            setattr(self, short, GeneratedFunction(self._lib, full, short))


@cache
def runtime_library() -> ctypes.CDLL:
    """The compiled library: every generated model plus the rollout driver."""
    return ctypes.CDLL(str(ensure_built()))


@cache
def model(name: str = "paper") -> GeneratedModel:
    """The compiled functions of model ``name`` ("paper", or another in the manifest)."""
    return GeneratedModel(name)


_paper = model("paper")
dynamics = _paper.dynamics
dynamics_jacobians = _paper.dynamics_jacobians
rk4_step = _paper.rk4_step
smc = _paper.smc
ekf_predict = _paper.ekf_predict
ekf_update = _paper.ekf_update
geometry = _paper.geometry
