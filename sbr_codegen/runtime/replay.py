"""The EKF over a recorded log, in one compiled call (``runtime/csrc/replay.c``).

The same filter as in the closed loop (:mod:`sbr_codegen.runtime.sim`): the scenario's P0,
Q, ekf_substeps and measurement variances (:func:`sbr_codegen.runtime.sensing.variances`
for a sensor set, ``[ekf] R`` for the full state), the robot's parameters, the estimate
starting at the scenario's initial state with the nominal rider, and, per row, the update
with the log's reading (linearised at the previous row's input) then the prediction with
the row's input over the time to the next row. A log of ``simulate --log-out`` replayed
with its scenario gives the loop's own estimates (tests/test_replay.py).

``frozen`` holds estimated constants fixed (their variances and process noise zero): a
batch fit (:mod:`sbr_codegen.studies.identify`) sets them instead of estimating them.

:func:`tangent_pass` is the fit's pass: the same filter with the rider held, returning the
whitened innovations and their exact derivatives with respect to chosen constants, the
generated forward sensitivities of every step (``codegen/replay_functions.py``) carried
along the log by ``sbr_replay_tangent`` in the same compiled call.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sensing
from sbr_codegen.runtime.logfile import Log
from sbr_codegen.runtime.manifest import ESTIMATED_NAMES, MANIFEST, STATE_NAMES
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.sensors import sensor_set
from sbr_codegen.runtime.sim import initial_estimate

_P = ctypes.POINTER(ctypes.c_double)


class ReplayC(ctypes.Structure):
    """Mirror of ``sbr_replay_cfg`` in replay.c."""

    _fields_ = [("n_rows", ctypes.c_int), ("m", ctypes.c_int), ("nxa", ctypes.c_int),
                ("nxa_h", ctypes.c_int), ("substeps", ctypes.c_int),
                ("update", ctypes.c_void_p), ("predict", ctypes.c_void_p),
                ("covariance", ctypes.c_void_p),
                ("p", _P), ("Q", _P), ("r", _P), ("t", _P), ("u", _P), ("z", _P),
                ("valid", _P), ("update_tangent", ctypes.c_void_p),
                ("predict_tangent", ctypes.c_void_p)]


@dataclass
class Pass:
    """One EKF pass over a log.

    Parameters
    ----------
    names : tuple of str
        The entries of xa (the states, M_R, L_r, the bias states when estimated).
    xa : numpy.ndarray, shape (rows, nxa)
        The posterior of every row.
    var : numpy.ndarray, shape (rows, nxa)
        Its variances.
    innovation : numpy.ndarray, shape (rows, m)
        z - h at the prediction, in the units of h; 0 where not used.
    S : numpy.ndarray, shape (rows, m, m)
        The innovation's covariance at the prediction.
    used : numpy.ndarray of bool, shape (rows, m)
        Where a reading updated the estimate.
    z : numpy.ndarray, shape (rows, m)
        The readings in the units of h (an encoder's counts as its angle), NaN where lost.
    rows : int
        The rows done (fewer than the log's: the estimate became non-finite there).
    """

    names: tuple[str, ...]
    xa: np.ndarray
    var: np.ndarray
    innovation: np.ndarray
    S: np.ndarray
    used: np.ndarray
    z: np.ndarray
    rows: int

    def whitened(self) -> np.ndarray:
        """Each row's innovation times S^-1/2 (over its used channels; 0 elsewhere): white
        with unit variance when the filter's model and noise are right.

        Returns
        -------
        numpy.ndarray, shape (rows, m)
            L^-1 nu with L L^T = S restricted to the used channels.
        """
        used = self.used[:self.rows].astype(float)
        S = self.S[:self.rows] * used[:, :, None] * used[:, None, :]
        S = S + np.eye(S.shape[1]) * (1.0 - used)[:, None, :]
        L = np.linalg.cholesky(S)
        return np.linalg.solve(L, (self.innovation[:self.rows] * used)[..., None])[..., 0]


def _lib() -> ctypes.CDLL:
    lib = g.runtime_library()
    lib.sbr_replay.restype = lib.sbr_replay_tangent.restype = ctypes.c_int
    return lib


@dataclass
class _Setup:
    """A pass's configuration and the arrays it points into (kept alive with it)."""

    cfg: ReplayC
    arrays: dict[str, np.ndarray]
    xa0: np.ndarray
    P0: np.ndarray
    z: np.ndarray
    zero_tangent: Callable[[np.ndarray, np.ndarray], np.ndarray]


def _setup(log: Log, sc: Scenario, p: np.ndarray | None,
           frozen: tuple[str, ...]) -> _Setup:
    """The filter's start, noise, readings and generated functions for ``log``."""
    s = sensor_set(log.sensors)
    sc = sc.with_changes(None, sensor_set=log.sensors)
    p = np.ascontiguousarray(sc.robot_params() if p is None else p, float)
    x0 = np.asarray(sc.x0, float)
    xa0, P0 = sensing.ekf_start(sc, initial_estimate(x0), sc.ekf.P0)
    Q = np.array(sensing.process_noise(sc), float)
    for name in frozen:  # held at p's value: no prior variance, no random walk
        i = len(STATE_NAMES) + ESTIMATED_NAMES.index(name)
        xa0[i] = p[g.PARAM_NAMES.index(name)]
        P0[i, :] = P0[:, i] = Q[i, :] = Q[:, i] = 0.0
    n, m, nxa = len(log.t), len(s.channels), len(xa0)
    model = g.model("paper")
    if s.full_state:
        z, r = log.z, np.diag(sc.ekf.R).copy()
        q = np.zeros(m)
    else:
        q, zero = sensing.encoder_start(sc, s, xa0, p)
        z = np.where(q > 0, log.z * q + zero, log.z)  # counts -> the angle h has
        r = sensing.variances(sc, s)

    def zero_tangent(dxa: np.ndarray, dp: np.ndarray) -> np.ndarray:
        """The tangent of the readings (an encoder's zero, h at the start) along (dxa, dp)."""
        if s.full_state:
            return np.zeros(m)
        full = np.r_[xa0[:sensing.NXA], np.zeros(len(s.biases))]
        dfull = np.r_[dxa[:sensing.NXA], np.zeros(len(s.biases))]
        _, dz = getattr(model, s.short("replay_measure"))(full, np.zeros(2), p, dfull, dp)
        return np.where(q > 0, dz, 0.0)

    valid = np.isfinite(z)
    arrays = {"p": p, "Q": np.asfortranarray(Q), "r": np.ascontiguousarray(r),
              "t": np.ascontiguousarray(log.t, float), "u": np.ascontiguousarray(log.u, float),
              "z": np.ascontiguousarray(np.where(valid, z, 0.0)),
              "valid": np.ascontiguousarray(valid, float)}
    bias = nxa > sensing.NXA
    suffix = "_bias" if bias else ""
    c = ReplayC(n_rows=n, m=m, nxa=nxa, nxa_h=sensing.NXA + len(s.biases),
                substeps=sc.simulation.ekf_substeps,
                update=None if s.full_state else
                getattr(model, s.short("ekf_update" + suffix)).address,
                predict=getattr(model, s.short("ekf_predict_bias")).address if bias else None,
                covariance=None if s.full_state else
                getattr(model, s.short("innovation_covariance")).address,
                update_tangent=getattr(model, s.short("replay_update" + suffix)).address,
                predict_tangent=(getattr(model, s.short("replay_predict_bias")) if bias
                                 else model.replay_predict).address,
                **{k: v.ctypes.data_as(_P) for k, v in arrays.items()})
    return _Setup(c, arrays, xa0, np.asfortranarray(P0), z, zero_tangent)


def ekf_pass(log: Log, sc: Scenario, p: np.ndarray | None = None,
             frozen: tuple[str, ...] = ()) -> Pass:
    """The EKF over ``log`` (module docstring).

    Parameters
    ----------
    log : Log
        The log (:func:`sbr_codegen.runtime.logfile.read`).
    sc : Scenario
        The robot's settings (``[ekf]``, ``[sensors]``, ``[robot]``, the initial state).
    p : numpy.ndarray, optional
        The parameters the EKF knows (default ``sc.robot_params()``).
    frozen : tuple of str, optional
        Estimated constants (M_R, L_r) held at p's values instead of estimated.

    Returns
    -------
    Pass
        The estimates, innovations and their covariances.
    """
    st = _setup(log, sc, p, frozen)
    n, m, nxa = len(log.t), st.cfg.m, st.cfg.nxa
    xa, var = np.zeros((n, nxa)), np.zeros((n, nxa))
    innovation, S, used = np.zeros((n, m)), np.zeros((n, m, m)), np.zeros((n, m))
    rows = _lib().sbr_replay(ctypes.byref(st.cfg), st.xa0.ctypes.data_as(_P),
                             st.P0.ctypes.data_as(_P),
                             *[a.ctypes.data_as(_P) for a in (xa, var, innovation, S, used)])
    names = (*STATE_NAMES, *ESTIMATED_NAMES,
             *(b["name"] for b in MANIFEST["sensors"][log.sensors]["biases"][:nxa - sensing.NXA]))
    return Pass(names, xa[:rows], var[:rows], innovation[:rows],
                S[:rows].transpose(0, 2, 1), used[:rows] > 0, st.z[:rows], rows)


def tangent_pass(log: Log, sc: Scenario, p: np.ndarray,
                 names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, int]:
    """The whitened innovations of the EKF over ``log`` with the rider held at p's values
    (:attr:`Pass.whitened`, computed in the generated step) and their exact derivatives
    with respect to the constants ``names``, in one compiled pass
    (``sbr_replay_tangent``: the generated forward sensitivities of each step,
    ``codegen/replay_functions.py``).

    Parameters
    ----------
    log : Log
        The log.
    sc : Scenario
        The robot's settings.
    p : numpy.ndarray
        The parameters (the rider's M_R, L_r among them, held: not estimated).
    names : tuple of str
        The constants to differentiate by (rows of the table).

    Returns
    -------
    tuple
        (e of shape (rows, m), de/dtheta of shape (rows, m, len(names)) in units of each
        constant, the rows done: fewer than the log's where the estimate became
        non-finite).
    """
    st = _setup(log, sc, p, ESTIMATED_NAMES)
    n, m, nxa, nd = len(log.t), st.cfg.m, st.cfg.nxa, len(names)
    dp, dxa0 = np.zeros((nd, len(g.PARAM_NAMES))), np.zeros((nd, nxa))
    for j, name in enumerate(names):
        dp[j, g.PARAM_NAMES.index(name)] = 1.0
        if name in ESTIMATED_NAMES:  # frozen in xa at p's value
            dxa0[j, len(STATE_NAMES) + ESTIMATED_NAMES.index(name)] = 1.0
    dz = np.array([st.zero_tangent(dxa0[j], dp[j]) for j in range(nd)])
    e, de = np.zeros((n, m)), np.zeros((n, m, nd))
    rows = _lib().sbr_replay_tangent(ctypes.byref(st.cfg), nd, st.xa0.ctypes.data_as(_P),
                                     st.P0.ctypes.data_as(_P),
                                     *[a.ctypes.data_as(_P) for a in (dxa0, dp, dz, e, de)])
    if rows < 0:
        raise ValueError(f"{nd} constants: a pass differentiates by 1 to "
                         f"{len(g.PARAM_NAMES)}")
    return e[:rows], de[:rows], rows
