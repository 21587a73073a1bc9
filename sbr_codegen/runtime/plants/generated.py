"""The generated models as plants: each advances the state by its generated RK4 step
(``<prefix>_rk4_step(x, u, p, d, dt) -> x_next``, CasADi's C calling convention), which the
rollout calls ``substeps`` times per controller period."""

from __future__ import annotations

import ctypes

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.plants import REGISTRY


def step_function(name: str) -> int:
    """The address of plant ``name``'s generated RK4 step, for the rollout's ``plant_rk4``.

    Parameters
    ----------
    name : str
        A plant of :data:`~sbr_codegen.runtime.plants.REGISTRY` (a generated model).

    Returns
    -------
    int
        The C function's address (ValueError, one line, for an unknown plant).
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown plant {name!r}; known: {', '.join(REGISTRY)}")
    return ctypes.cast(g.model(name).rk4_step._fn, ctypes.c_void_p).value
