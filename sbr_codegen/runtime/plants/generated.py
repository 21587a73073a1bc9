"""The generated models as plants: ``substeps`` x ``<prefix>_rk4_step`` per period.

The C side is ``sbr_generated_plant_step`` of ``runtime/csrc/rollout.c`` (in the runtime
library, with the generated code); this module fills its context.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import compiled as g

_P = ctypes.POINTER(ctypes.c_double)


class PlantC(ctypes.Structure):
    """Mirror of ``sbr_plant`` in rollout.c: step, reset (NULL: stateless), context."""

    _fields_ = [("step", ctypes.c_void_p), ("reset", ctypes.c_void_p), ("ctx", ctypes.c_void_p)]


class GeneratedCtx(ctypes.Structure):
    """Mirror of ``sbr_generated_plant`` in rollout.c."""

    _fields_ = [("rk4", ctypes.c_void_p), ("p", _P), ("substeps", ctypes.c_int)]


@dataclass
class GeneratedPlant:
    """One run's generated plant: the struct the rollout calls and the buffers it reads.

    Parameters
    ----------
    c : PlantC
        The ``sbr_plant`` struct.
    ctx : GeneratedCtx
        Its context (the RK4 step, p, substeps).
    p : numpy.ndarray
        The parameters the context points to.
    """

    c: PlantC
    ctx: GeneratedCtx
    p: np.ndarray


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
    ctx = GeneratedCtx(rk4=g.model(model).rk4_step.address, p=p.ctypes.data_as(_P),
                       substeps=substeps)
    lib = g.runtime_library()
    step = ctypes.cast(lib.sbr_generated_plant_step, ctypes.c_void_p).value
    return GeneratedPlant(PlantC(step, None, ctypes.addressof(ctx)), ctx, p)
