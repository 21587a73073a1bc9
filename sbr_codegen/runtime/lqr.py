"""LQR design on the generated linearisation, and the ELQR gain table (NumPy, no SymPy).

- :func:`linearize`: (A, B) = the generated ``dynamics_jacobians`` at the upright
  (x = 0, u = 0, d = 0), the rider in ``p``; a thin stand-in for the runtime faces'
  ``linearize`` (which returns a ``control.StateSpace`` of the same matrices).
- :func:`weights`: Bryson's rule from the scenario's [lqr] maxima,
  Q = diag(1 / max_state^2), R = diag(1 / max_input^2).
- :func:`lqr_gain`: K of u = -K x from SciPy's ``solve_continuous_are`` (K = R^-1 B^T X),
  or from ``control.lqr`` (python-control, the ``[control]`` extra), which agrees.
- :func:`schedule`: ELQR's gains as a function of the rider, a table of exact LQR gains
  over (M_R, L_r), interpolated in C (``rollout.c``, ``sbr_scheduled_gains``). It is solved
  at run time, not at generation time, because Q and R are scenario settings (and the
  generated C must not depend on a LAPACK build): once per process and weights, by
  Newton-Kleinman iterations warm-started from the neighbouring node (the exact solve
  where that gain does not stabilise). The grid is uniform in (sqrt M_R, sqrt L_r): the
  gain changes fastest for light and short riders, and the square-root spacing makes
  bilinear interpolation about 6x more accurate than a uniform grid with as many nodes
  (the docs' "Controllers" page measures the error).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import cache

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.manifest import INPUT_NAMES, PARAM_NAMES, STATE_NAMES
from sbr_codegen.runtime.scenario import Scenario, ScenarioError

NX, NU = len(STATE_NAMES), len(INPUT_NAMES)
NK_TOLERANCE = 1e-12  # Newton-Kleinman: stop when a step changes K by less (relative)
NK_MAX_STEPS = 50


def linearize(p: np.ndarray, model: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """The linearisation at the upright (x = 0, u = 0, d = 0) from the generated Jacobians.

    Parameters
    ----------
    p : numpy.ndarray, shape (14,)
        The parameters (the rider in them).
    model : str, optional
        The generated model (default "paper").

    Returns
    -------
    A : numpy.ndarray, shape (6, 6)
        df/dx.
    B : numpy.ndarray, shape (6, 2)
        df/du.
    """
    A, B, _ = g.model(model).dynamics_jacobians(np.zeros(NX), np.zeros(NU), p, np.zeros(3))
    return A, B


def weights(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's rule: Q = diag(1 / max_i^2) over the states, R likewise over the inputs.

    Parameters
    ----------
    sc : Scenario
        Its ``[lqr]`` gives ``max_<state>`` and ``max_<input>``.

    Returns
    -------
    Q : numpy.ndarray, shape (6, 6)
        The state weight.
    R : numpy.ndarray, shape (2, 2)
        The input weight.
    """
    q = [getattr(sc.lqr, f"max_{n}") for n in STATE_NAMES]
    r = [getattr(sc.lqr, f"max_{n}") for n in INPUT_NAMES]
    return np.diag(1 / np.square(q)), np.diag(1 / np.square(r))


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
             backend: str = "scipy") -> np.ndarray:
    """The LQR gain K (u = -K x, K = R^-1 B^T X with X the stabilising solution of the
    continuous algebraic Riccati equation): SciPy's ``solve_continuous_are``, or
    ``control.lqr`` (python-control, the ``[control]`` extra) with ``backend="control"``.
    python-control solves the same equation with the same SciPy routine (without slycot)
    and its gain agrees to rounding (tests/test_controllers.py), but importing it costs
    about 1.5 s against SciPy's 0.5 s, so SciPy is the default.

    Parameters
    ----------
    A : numpy.ndarray, shape (6, 6)
        df/dx.
    B : numpy.ndarray, shape (6, 2)
        df/du.
    Q : numpy.ndarray, shape (6, 6)
        The state weight.
    R : numpy.ndarray, shape (2, 2)
        The input weight.
    backend : str, optional
        "scipy" (default) or "control".

    Returns
    -------
    numpy.ndarray, shape (2, 6)
        K.
    """
    if backend == "control":
        import control

        return np.asarray(control.lqr(A, B, Q, R)[0], dtype=float)
    if backend != "scipy":
        raise ValueError(f"unknown LQR backend {backend!r}; expected scipy or control")
    from scipy.linalg import solve_continuous_are

    return np.linalg.solve(R, B.T @ solve_continuous_are(A, B, Q, R))


def _designed(sc: Scenario, design, *args):
    """``design(*args)``, or one ScenarioError line when the [lqr] settings admit none."""
    try:
        return design(*args)
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        raise ScenarioError(f"{sc.source}: the [lqr] settings give no LQR design "
                            f"({type(exc).__name__}: {exc}); expected other weights or "
                            "schedule maxima") from None


def nominal_gain(sc: Scenario) -> np.ndarray:
    """LQR's gains: K at the scenario's robot and the nominal rider. Like the SMC, the LQR is
    designed on the paper's model whatever the plant.

    Parameters
    ----------
    sc : Scenario
        Its ``[lqr]`` weights and its robot.

    Returns
    -------
    numpy.ndarray, shape (12,)
        K row-major, the order of the ``lqr`` law's gains (ScenarioError, one line, when
        the weights admit no design).
    """
    Q, R = weights(sc)
    return _designed(sc, _nominal, Q.tobytes(), R.tobytes(),
                     sc.robot_params().tobytes()).copy()


def _matrices(q: bytes, r: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Q, R back from the bytes the caches are keyed on."""
    return np.frombuffer(q).reshape(NX, NX), np.frombuffer(r).reshape(NU, NU)


@cache
def _nominal(q: bytes, r: bytes, p: bytes) -> np.ndarray:
    Q, R = _matrices(q, r)
    return lqr_gain(*linearize(np.frombuffer(p)), Q, R).ravel()


def _newton_kleinman(A: np.ndarray, B: np.ndarray, K: np.ndarray, Q: np.ndarray,
                     R: np.ndarray) -> np.ndarray:
    """Batched Newton-Kleinman for the CARE: (A - B K)^T X + X (A - B K) = -(Q + K^T R K),
    K <- R^-1 B^T X, from stabilising gains K (arrays stacked over the first axis)."""
    eye = np.eye(NX)
    for _ in range(NK_MAX_STEPS):
        Acl_T = np.swapaxes(A - B @ K, 1, 2)
        lyap = np.einsum("ij,nkl->nikjl", eye, Acl_T) + np.einsum("nij,kl->nikjl", Acl_T, eye)
        rhs = -(Q + np.swapaxes(K, 1, 2) @ R @ K)
        X = np.linalg.solve(lyap.reshape(-1, NX * NX, NX * NX),
                            rhs.reshape(-1, NX * NX, 1)).reshape(-1, NX, NX)
        K_new = np.linalg.solve(R, np.swapaxes(B, 1, 2) @ (X + np.swapaxes(X, 1, 2)) / 2)
        step = np.abs(K_new - K).max(axis=(1, 2)) / np.abs(K_new).max(axis=(1, 2))
        K = K_new
        if step.max() <= NK_TOLERANCE:
            return K
    raise RuntimeError("Newton-Kleinman did not converge for the ELQR gain table")


class Schedule(ctypes.Structure):
    """Mirror of ``sbr_schedule`` in rollout.c: gains on a grid uniform in sqrt(M_R),
    sqrt(L_r) from 0 to the maxima, [M_R][L_r][gain], row-major."""

    _fields_ = [("table", ctypes.POINTER(ctypes.c_double)), ("n_M_R", ctypes.c_int),
                ("n_L_r", ctypes.c_int), ("n_gains", ctypes.c_int),
                ("sqrt_M_R_max", ctypes.c_double), ("sqrt_L_r_max", ctypes.c_double)]


@dataclass(frozen=True)
class GainTable:
    """Exact LQR gains at the nodes of ELQR's table and their C view.

    Parameters
    ----------
    M_R : numpy.ndarray
        The nodes' rider masses [kg].
    L_r : numpy.ndarray
        The nodes' rider heights [m].
    gains : numpy.ndarray, shape (n_M_R, n_L_r, 12)
        K at each node, row-major.
    c : Schedule
        The same table as ``rollout.c`` reads it.
    """

    M_R: np.ndarray
    L_r: np.ndarray
    gains: np.ndarray
    c: Schedule


def grid(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The nodes of the gain table: uniform in sqrt(M_R) and sqrt(L_r).

    Parameters
    ----------
    sc : Scenario
        Its ``[lqr]`` schedule maxima and node counts.

    Returns
    -------
    M_R : numpy.ndarray
        Masses from 0 to ``schedule_M_R_max`` [kg].
    L_r : numpy.ndarray
        Heights from 0 to ``schedule_L_r_max`` [m].
    """
    s = sc.lqr
    return (np.linspace(0, np.sqrt(s.schedule_M_R_max), s.schedule_n_M_R) ** 2,
            np.linspace(0, np.sqrt(s.schedule_L_r_max), s.schedule_n_L_r) ** 2)


def schedule(sc: Scenario) -> GainTable:
    """ELQR's gain table for the scenario's weights, grid and robot (cached per process).

    Parameters
    ----------
    sc : Scenario
        Its ``[lqr]`` weights and schedule, and its robot.

    Returns
    -------
    GainTable
        The exact gains at every node (ScenarioError, one line, when the weights admit no
        design).
    """
    Q, R = weights(sc)
    mr, lr = grid(sc)
    return _designed(sc, _table, Q.tobytes(), R.tobytes(), mr.tobytes(), lr.tobytes(),
                     sc.robot_params().tobytes())


@cache
def _table(q: bytes, r: bytes, mr_b: bytes, lr_b: bytes, p_b: bytes) -> GainTable:
    Q, R = _matrices(q, r)
    mr, lr = np.frombuffer(mr_b), np.frombuffer(lr_b)
    robot = dict(zip(PARAM_NAMES, np.frombuffer(p_b), strict=True))
    table = np.empty((len(mr), len(lr), NU, NX))
    previous = None
    for i, m in enumerate(mr):  # each M_R row from the row before it, all L_r at once
        AB = [linearize(g.params(**{**robot, "M_R": m, "L_r": l})) for l in lr]
        A, B = (np.array(x) for x in zip(*AB, strict=True))
        if previous is None:
            previous = np.array([lqr_gain(A[0], B[0], Q, R)] * len(lr))
        stable = np.array([np.linalg.eigvals(a - b @ k).real.max() < 0
                           for a, b, k in zip(A, B, previous, strict=True)])
        start = previous.copy()
        for j in np.flatnonzero(~stable):  # the neighbour does not stabilise: solve exactly
            start[j] = lqr_gain(A[j], B[j], Q, R)
        table[i] = previous = _newton_kleinman(A, B, start, Q, R)
    flat = np.ascontiguousarray(table.reshape(len(mr), len(lr), NU * NX))
    c = Schedule(flat.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), len(mr), len(lr),
                 NU * NX, float(np.sqrt(mr[-1])), float(np.sqrt(lr[-1])))
    return GainTable(mr, lr, flat, c)


def interpolated(tab: GainTable, M_R: float, L_r: float) -> np.ndarray:
    """The C interpolation of ``tab`` at one rider (``sbr_scheduled_gains``), for tests
    and the error measurement.

    Parameters
    ----------
    tab : GainTable
        The table.
    M_R : float
        The rider's mass [kg].
    L_r : float
        The rider's height [m].

    Returns
    -------
    numpy.ndarray, shape (12,)
        The bilinearly interpolated K, row-major (the edge's gain outside the grid).
    """
    lib = g.runtime_library()
    lib.sbr_scheduled_gains.restype = None
    out = np.empty(tab.gains.shape[-1])
    lib.sbr_scheduled_gains(ctypes.byref(tab.c), ctypes.c_double(M_R), ctypes.c_double(L_r),
                            out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    return out
