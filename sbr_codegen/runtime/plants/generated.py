"""The generated models as plants: ``substeps`` x ``<prefix>_rk4_step`` per period.

The C side is ``sbr_generated_plant_step`` and ``_reset`` of ``runtime/csrc/rollout.c``
(in the runtime library, with the generated code); this module fills its context. The
step is called as ``<prefix>_rk4_step_hoisted`` with the run constants that the reset
computes from the true parameters (``codegen/hoisting.py``).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import compiled as g

_P = ctypes.POINTER(ctypes.c_double)


class PlantC(ctypes.Structure):
    """Mirror of ``sbr_plant`` in rollout.c: step, reset (NULL: stateless), context, and an
    engine's own sensor reading (NULL: the rollout computes a generated plant's)."""

    _fields_ = [("step", ctypes.c_void_p), ("reset", ctypes.c_void_p), ("ctx", ctypes.c_void_p),
                ("sense", ctypes.c_void_p)]


class GeneratedCtx(ctypes.Structure):
    """Mirror of ``sbr_generated_plant`` in rollout.c."""

    _fields_ = [("rk4", ctypes.c_void_p), ("constants", ctypes.c_void_p), ("p", _P),
                ("c", _P), ("substeps", ctypes.c_int)]


@dataclass
class GeneratedPlant:
    """One run's generated plant: the struct the rollout calls and the buffers it reads.

    Parameters
    ----------
    c : PlantC
        The ``sbr_plant`` struct.
    ctx : GeneratedCtx
        Its context (the hoisted RK4 step and its constants' function, p, c, substeps).
    p : numpy.ndarray
        The parameters the context points to.
    run_constants : numpy.ndarray
        The step's run constants c, which the C side's reset computes from p.
    """

    c: PlantC
    ctx: GeneratedCtx
    p: np.ndarray
    run_constants: np.ndarray


def plant(model: str, p: np.ndarray, substeps: int) -> GeneratedPlant:
    """A generated model as the plant of one run.

    Parameters
    ----------
    model : str
        A generated model of the manifest.
    p : numpy.ndarray
        Its true parameters.
    substeps : int
        RK4 steps per controller period.

    Returns
    -------
    GeneratedPlant
        The plant (its buffers kept alive with it).
    """
    p = np.ascontiguousarray(p, float)
    constants, step_fn = g.model(model).hoisted("rk4_step")
    run_constants = np.zeros(constants.outs[0][1])
    ctx = GeneratedCtx(rk4=step_fn.address, constants=constants.address,
                       p=p.ctypes.data_as(_P), c=run_constants.ctypes.data_as(_P),
                       substeps=substeps)
    lib = g.runtime_library()
    step, reset = (ctypes.cast(getattr(lib, f"sbr_generated_plant_{f}"), ctypes.c_void_p).value
                   for f in ("step", "reset"))
    return GeneratedPlant(PlantC(step, reset, ctypes.addressof(ctx)), ctx, p, run_constants)
