"""The paper's model with the motors' inductance (``paper_inductance``) as a plant.

Its state is the paper's six and the armature currents i_L, i_R (derivation/inductance.py);
the plant keeps all eight and reports the six (``runtime/csrc/extended_plant.c``), so every
controller and the EKF run on it unchanged. The currents make it stiff: they relax in
tau = L_i / r, which a small inductance makes far shorter than Ts. Each period therefore
takes as many RK4 substeps as keep a substep within ``[inductance] step_per_tau`` of tau
(at least ``[simulation] substeps``); the convergence study behind the default is
:mod:`sbr_codegen.bench.inductance`. At L_i = 0 (the paper's Table 8) Eq 30 is Eq 43 and
the variant is the paper's model: the plant is then the paper's.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from sbr_codegen.runtime.manifest import PARAM_NAMES

if TYPE_CHECKING:
    from sbr_codegen.runtime.plants.generated import PlantC

MODEL = "paper_inductance"
#: The constants of the current's time constant tau = L_i / r (Eq 30).
_L_I, _R = PARAM_NAMES.index("L_i"), PARAM_NAMES.index("r")
_P = ctypes.POINTER(ctypes.c_double)


class ExtendedCtx(ctypes.Structure):
    """Mirror of ``sbr_extended_plant`` in extended_plant.c."""

    _fields_ = [("rk4", ctypes.c_void_p), ("constants", ctypes.c_void_p),
                ("quasi_static", ctypes.c_void_p), ("p", _P),
                ("substeps", ctypes.c_int), ("nx", ctypes.c_int), ("fresh", ctypes.c_int),
                ("state", _P), ("c", _P)]


@dataclass(eq=False)
class InductancePlant:
    """One run's paper_inductance plant: the struct the rollout calls and its buffers.

    Parameters
    ----------
    c : PlantC
        The ``sbr_plant`` struct.
    ctx : ExtendedCtx
        Its context (RK4 step, quasi-static currents, p, substeps, the state).
    p : numpy.ndarray
        The parameters the context points to.
    state : numpy.ndarray, shape (NX,)
        The model's whole state as the C side advances it (the currents last).
    run_constants : numpy.ndarray
        The RK4 step's run constants, which the C side's reset computes
        (codegen/hoisting.py).
    """

    c: PlantC
    ctx: ExtendedCtx
    p: np.ndarray
    state: np.ndarray
    run_constants: np.ndarray


def tau(p: np.ndarray) -> float:
    """The armature's time constant.

    Parameters
    ----------
    p : numpy.ndarray
        The parameters.

    Returns
    -------
    float
        tau = L_i / r [s] (Eq 30: the current's decay; 0 at the paper's L_i = 0).
    """
    return float(p[_L_I] / p[_R])


def steps_per_period(sc: Any, p: np.ndarray | None = None) -> int:
    """RK4 substeps of the plant per controller period.

    Parameters
    ----------
    sc : Scenario
        Its Ts, ``[simulation] substeps`` and ``[inductance] step_per_tau``.
    p : numpy.ndarray, optional
        The plant's parameters (default ``sc.plant_params()``).

    Returns
    -------
    int
        The smallest count, at least ``[simulation] substeps`` and ``[inductance]
        min_substeps``, whose substep is at most step_per_tau * tau (``[simulation]
        substeps`` alone at L_i = 0, the paper's model).
    """
    p = sc.plant_params() if p is None else p
    t, ind = tau(p), sc.inductance
    if t == 0.0:
        return sc.simulation.substeps
    need = sc.simulation.Ts / (ind.step_per_tau * t)
    # (1 - 1e-12): a quotient that is a whole number up to rounding (2.0000000000000004)
    # asks for that number.
    return max(sc.simulation.substeps, ind.min_substeps, math.ceil(need * (1 - 1e-12)))


def plant(sc: Any, p: np.ndarray) -> Any:
    """The paper_inductance plant of one run.

    Parameters
    ----------
    sc : Scenario
        The scenario (Ts, substeps, ``[inductance]``).
    p : numpy.ndarray
        The true parameters.

    Returns
    -------
    InductancePlant or GeneratedPlant
        The plant (the paper's model at L_i = 0).
    """
    from sbr_codegen.runtime import compiled as g  # builds the library: not on import
    from sbr_codegen.runtime.plants import generated
    from sbr_codegen.runtime.plants.generated import PlantC

    if tau(p) == 0.0:
        return generated.plant("paper", p, sc.simulation.substeps)
    m = g.model(MODEL)
    p = np.ascontiguousarray(p, float)
    state = np.zeros(m.nx)
    qs = m.quasi_static.address if sc.inductance.initial_current == "quasi_static" else None
    constants, step_fn = m.hoisted("rk4_step")
    run_constants = np.zeros(constants.outs[0][1])
    ctx = ExtendedCtx(rk4=step_fn.address, constants=constants.address,
                      quasi_static=qs, p=p.ctypes.data_as(_P),
                      substeps=steps_per_period(sc, p), nx=m.nx,  # fresh: set by reset
                      state=state.ctypes.data_as(_P), c=run_constants.ctypes.data_as(_P))
    lib = g.runtime_library()
    step, reset = (ctypes.cast(getattr(lib, f"sbr_extended_plant_{f}"), ctypes.c_void_p).value
                   for f in ("step", "reset"))
    return InductancePlant(PlantC(step, reset, ctypes.addressof(ctx)), ctx, p, state,
                           run_constants)
