"""NumPy face of the generated C library. Importing this module never runs SymPy.

The names, orders and nominal values come from ``generated/manifest.json``; the
functions are the compiled ``generated/<prefix>.c`` (built on first use if missing or
stale, :mod:`sbr_codegen.runtime.build`). Every function checks its argument shapes and
returns NumPy arrays::

    from sbr_codegen.runtime import compiled as g
    p = g.params(M_R=200.0, L_r=3.0)
    x_dot = g.dynamics(x, u, p, d)            # one point: (6,)
    X_next = g.rk4_step(X, u, p, d, 1e-3)     # X of shape (N, 6): (N, 6), one C call

Module-level functions are the paper's model; ``model("lagrangian")`` gives another.
A single-point call costs about 2 µs (per-thread prebuilt buffers, one ctypes call); a
batch loops in C (``runtime/csrc/batch.c``) at close to the C cost per point.
"""

from __future__ import annotations

import ctypes
import os
import threading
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
    ND,
    NOMINAL,
    NP,
    NREF,
    NU,
    NX,
    NXA,
    PARAM_NAMES,
    REFERENCE_NAMES,
    SIGNATURES,
    STATE_NAMES,
    XA_ESTIMATED,
    params,
)

__all__ = ["STATE_NAMES", "INPUT_NAMES", "DISTURBANCE_NAMES", "PARAM_NAMES", "REFERENCE_NAMES",
           "GAIN_NAMES", "ESTIMATED_INDEX", "NOMINAL", "SIGNATURES", "NX", "NU", "ND", "NP",
           "NREF", "NXA", "XA_ESTIMATED", "params", "model",
           "runtime_library", "CompilerNotFound", "dynamics", "dynamics_jacobians", "rk4_step",
           "smc", "ekf_predict", "ekf_update", "ekf_update_diagonal", "geometry"]

CASADI_INT = ctypes.c_longlong  # generated/<prefix>.h: #define casadi_int long long int
_void_p = ctypes.c_void_p
_ndarray, _float = np.ndarray, float
#: Threads a batch call uses unless told (batch.c keeps to one below 2,048 points each).
THREADS: int = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
    (os.cpu_count() or 1)


def _dims(rows: int, cols: int) -> str:
    return "" if rows == cols == 1 else f"[{rows}]" if cols == 1 else f"[{rows}x{cols}]"


def _block(items: list[tuple[str, int, int]]) -> tuple[np.ndarray, list[np.ndarray]]:
    """One zeroed buffer for one point of every item, and each item's view of it
    (matrices column-major, as CasADi stores them)."""
    block = np.zeros(sum(r * c for _, r, c in items))
    views, k = [], 0
    for _, r, c in items:
        views.append(block[k:k + r * c].reshape((r, c), order="F") if c > 1 else block[k:k + r])
        k += r * c
    return block, views


class _PointBuffers(threading.local):
    """One thread's buffers for single-point calls and the pointer arrays to them, built
    once: a call copies the values in (cheaper than reading an array's address) and
    passes nothing but two prebuilt arrays; being per thread, calls never share them.

    ``bufs`` = (input views, arg pointers, res pointers, output block, output views), one
    tuple because each attribute read of a thread-local costs as much as a copy."""

    def __init__(self, args: list, outs: list):
        _, ins = _block(args)
        out_block, out_views = _block(outs)
        arg = (_void_p * max(len(args), 1))(*[a.ctypes.data for a in ins])
        res = (_void_p * len(outs))(*[o.ctypes.data for o in out_views])
        self.bufs = (ins, arg, res, out_block, out_views)


class GeneratedFunction:
    """One compiled function called through its C API (no CasADi in the call path).

    ``f(*args)`` evaluates one point: arguments are shape-checked, outputs are fresh NumPy
    arrays (column vectors flattened, matrices 2-D, scalars as float). Any argument may
    instead carry a leading batch axis of N points (``(N, rows)`` for a vector, ``(N,)``
    for a scalar, ``(N, rows, cols)`` for a matrix); the others are broadcast to every
    point, all N points are evaluated in one C call (``runtime/csrc/batch.c``, on up to
    ``threads`` threads) and every output gains the same leading axis.

    Parameters
    ----------
    lib : ctypes.CDLL
        The compiled runtime library (:func:`runtime_library`).
    full_name : str
        The C function, ``<prefix>_<name>`` (e.g. ``sbr_paper_dynamics``).
    name : str
        Its name without the prefix, the key of its signature in the manifest.
    sig : dict
        Its signature in the manifest (``args``, ``outs``: name, rows, cols each).
    """

    def __init__(self, lib: ctypes.CDLL, full_name: str, name: str, sig: dict):
        self.name = name
        self.args = [tuple(a) for a in sig["args"]]
        self.outs = [tuple(o) for o in sig["outs"]]
        self._fn = getattr(lib, full_name)  # restype int, argtypes unset: the cheapest call
        self._fn.restype = ctypes.c_int
        self.address: int = ctypes.cast(self._fn, _void_p).value
        sizes = [CASADI_INT() for _ in range(4)]
        getattr(lib, full_name + "_work")(*map(ctypes.byref, sizes))
        if sizes[2].value or sizes[3].value:  # batch.c and _PointBuffers rely on this
            raise RuntimeError(f"{full_name} needs work memory; the runtime passes none")
        self._batch = _batch_entry(lib)
        self._shapes = [(r, c) if c > 1 else (r,) for _, r, c in self.args]
        self._n_args = len(self._shapes)
        self._scalar_out = [r == c == 1 for _, r, c in self.outs]
        self._all_scalar = all(self._scalar_out)
        self._one_vector = len(self.outs) == 1 and self.outs[0][2] == 1 and \
            not self._scalar_out[0]
        self._local = _PointBuffers(self.args, self.outs)
        self.__doc__ = (f"{name}({', '.join(a + _dims(r, c) for a, r, c in self.args)}) -> "
                        f"{', '.join(o + _dims(r, c) for o, r, c in self.outs)}")

    def __repr__(self) -> str:
        return f"<generated {self.__doc__}>"

    def __call__(self, *values, threads: int | None = None):
        if len(values) != self._n_args:
            return self._general(values, threads)
        ins, arg, res, out_block, outs = self._local.bufs
        for v, buf, shape in zip(values, ins, self._shapes):  # noqa: B905 (lengths equal)
            if v.__class__ is _ndarray and v.shape == shape:  # fast path: one point
                buf[...] = v
            elif v.__class__ is _float and shape == (1,):
                buf[0] = v  # ten times cheaper than buf[...] = v for a float
            else:
                return self._general(values, threads)
        if self._fn(arg, res, None, None, 0):
            raise RuntimeError(f"{self.name}: generated function returned an error")
        return out_block.copy() if self._one_vector else self._unpack(out_block, outs)

    def _unpack(self, block: np.ndarray, outs: list[np.ndarray]):
        """Fresh outputs of a single-point call: floats for scalars, arrays otherwise."""
        if self._all_scalar:
            values = block.tolist()
            return values[0] if len(values) == 1 else tuple(values)
        values = [float(o[0]) if s else o.copy()
                  for o, s in zip(outs, self._scalar_out, strict=True)]
        return values[0] if len(values) == 1 else tuple(values)

    def _general(self, values: tuple, threads: int | None):
        """Any call the fast path does not take: lists, other shapes, batches."""
        if len(values) != len(self.args):
            raise TypeError(f"{self.name}() takes {len(self.args)} arguments "
                            f"({', '.join(a for a, _, _ in self.args)}), got {len(values)}")
        arrays, n, first = [], None, None
        for v, (arg, rows, cols), shape in zip(values, self.args, self._shapes, strict=True):
            a = np.asarray(v, dtype=float)
            if a.shape in _point_shapes(rows, cols):
                arrays.append((a, False))
                continue
            core = () if rows == cols == 1 else shape
            if a.ndim != len(core) + 1 or a.shape[1:] != core:
                one = str(shape) if core else "a scalar"
                many = "(N" + "".join(f", {k}" for k in core) + ("" if core else ",") + ")"
                raise ValueError(f"{self.name}: argument {arg!r} has shape {a.shape}, expected "
                                 f"{one} or {many} for N points")
            if n is None:
                n, first = a.shape[0], arg
            elif a.shape[0] != n:
                raise ValueError(f"{self.name}: argument {arg!r} has shape {a.shape}, "
                                 f"{a.shape[0]} points, but {first!r} has {n}; batched "
                                 "arguments must have the same N")
            arrays.append((a, True))
        if n is None:  # one point: now in the exact shapes of the fast path
            return self(*[a.reshape(shape) for (a, _), shape in
                          zip(arrays, self._shapes, strict=True)])
        return self._call_batch(arrays, n, THREADS if threads is None else threads)

    def _call_batch(self, arrays: list[tuple[np.ndarray, bool]], n: int, threads: int):
        if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
            raise ValueError(f"{self.name}: threads must be a positive integer, got {threads!r}")
        ins, strides = [], []
        for (a, batched), (_, rows, cols) in zip(arrays, self.args, strict=True):
            if batched:  # each point's block contiguous, matrices column-major
                ins.append(np.ascontiguousarray(a.transpose(0, 2, 1) if cols > 1 else a))
                strides.append(rows * cols)
            else:
                ins.append(np.asfortranarray(a.reshape(rows, cols)) if cols > 1
                           else np.ascontiguousarray(a.reshape(-1)))
                strides.append(0)
        outs = [np.empty((n, c, r) if c > 1 else (n, r) if r > 1 else (n,))
                for _, r, c in self.outs]
        status = self._batch(
            self.address, len(ins), (_void_p * len(ins))(*[a.ctypes.data for a in ins]),
            (ctypes.c_longlong * len(ins))(*strides), len(outs),
            (_void_p * len(outs))(*[o.ctypes.data for o in outs]),
            (ctypes.c_longlong * len(outs))(*[r * c for _, r, c in self.outs]), n, threads)
        if status:
            raise RuntimeError(f"{self.name}: batch evaluation failed (status {status})")
        outs = [o.transpose(0, 2, 1) if c > 1 else o
                for o, (_, _, c) in zip(outs, self.outs, strict=True)]
        return outs[0] if len(outs) == 1 else tuple(outs)


def _point_shapes(rows: int, cols: int) -> tuple[tuple[int, ...], ...]:
    """The shapes one point of a (rows, cols) argument may have."""
    if rows == cols == 1:
        return (), (1,), (1, 1)
    return ((rows,), (rows, 1)) if cols == 1 else ((rows, cols),)


@cache
def _batch_entry(lib: ctypes.CDLL):
    """``sbr_batch_eval`` of runtime/csrc/batch.c with its argument types."""
    f = lib.sbr_batch_eval
    f.restype = ctypes.c_int
    f.argtypes = [_void_p, ctypes.c_int, _void_p, _void_p, ctypes.c_int, _void_p, _void_p,
                  ctypes.c_longlong, ctypes.c_int]
    return f


class GeneratedModel:
    """All compiled functions of one model prefix, as attributes named without it
    (``model("paper").dynamics`` is ``sbr_paper_dynamics``), with the model's own state
    (``state_names``: the paper's six, or a variant's that starts with them).

    Parameters
    ----------
    name : str
        A model of the manifest (ValueError naming the known ones for another).
    """

    def __init__(self, name: str):
        info = MANIFEST["models"].get(name)
        if info is None:
            raise ValueError(f"unknown model {name!r}; known: {', '.join(MANIFEST['models'])}")
        self.name, self.prefix = name, info["prefix"]
        self.state_names: tuple[str, ...] = tuple(info["state_names"])
        #: Constants the table lets be 0 at which this model's x_dot is undefined
        #: (paper_inductance: L_i, where it is the paper's model, Eq 43).
        self.singular_at_zero: tuple[str, ...] = tuple(info["singular_at_zero"])
        self._hoisted: dict[str, dict[str, str]] = info["hoisted"]
        self.library: Path = ensure_built()
        self._lib = runtime_library()
        for full in info["functions"]:
            short = full.removeprefix(self.prefix + "_")
            setattr(self, short, GeneratedFunction(self._lib, full, short,
                                                   info["signatures"][short]))

    @property
    def nx(self) -> int:
        """The number of states of this model."""
        return len(self.state_names)

    def hoisted(self, short: str) -> tuple[GeneratedFunction, GeneratedFunction] | None:
        """A kernel's run-constant pair (``codegen/hoisting.py``).

        Parameters
        ----------
        short : str
            The kernel's name without the prefix (``rk4_step``, ``smc``, ...).

        Returns
        -------
        (GeneratedFunction, GeneratedFunction) or None
            ``<short>_constants`` (p -> c, once per run) and ``<short>_hoisted`` (the
            kernel's arguments and c), or None for a kernel without run constants.
        """
        pair = self._hoisted.get(short)
        return None if pair is None else (getattr(self, pair["constants"]),
                                          getattr(self, pair["hoisted"]))

    def check_params(self, p, where: str) -> None:
        """Refuse parameters at which this model's x_dot is undefined.

        Parameters
        ----------
        p : array_like
            The parameter vector (PARAM_NAMES order), or a batch of them.
        where : str
            The caller, for the message.

        Returns
        -------
        None
            ValueError (one line) if a constant of :attr:`singular_at_zero` is 0 in ``p``.
        """
        p = np.asarray(p, dtype=float)
        if p.ndim == 0 or p.shape[-1] != len(PARAM_NAMES):
            return  # a wrong shape is the generated function's own refusal
        for name in self.singular_at_zero:
            if np.any(p[..., PARAM_NAMES.index(name)] == 0.0):
                raise ValueError(
                    f"{where}: model {self.name} needs {name} > 0 in p ({name} = 0 makes its "
                    f"x_dot undefined: that limit is the paper's model, model='paper')")


@cache
def runtime_library() -> ctypes.CDLL:
    """The compiled library: every generated model plus the rollout driver.

    Returns
    -------
    ctypes.CDLL
        Loaded once (built first if missing or stale).
    """
    return ctypes.CDLL(str(ensure_built()))


@cache
def model(name: str = "paper") -> GeneratedModel:
    """The compiled functions of one generated model.

    Parameters
    ----------
    name : str, optional
        "paper" (default), or another model of the manifest ("lagrangian",
        "lagrangian_relative").

    Returns
    -------
    GeneratedModel
        Its functions, loaded once per process.
    """
    return GeneratedModel(name)


_paper = model("paper")
dynamics = _paper.dynamics
dynamics_jacobians = _paper.dynamics_jacobians
rk4_step = _paper.rk4_step
smc = _paper.smc
ekf_predict = _paper.ekf_predict
ekf_update = _paper.ekf_update
ekf_update_diagonal = _paper.ekf_update_diagonal
geometry = _paper.geometry
