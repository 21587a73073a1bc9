"""``replay``: the rider (and with ``--fit`` the robot's constants) from a recorded log.

1. The EKF over the log (:func:`sbr_codegen.runtime.replay.ekf_pass`): M_R, L_r and their
   2-sigma bands over time, the innovations.
2. Their whiteness: the innovations normalised by their covariance (e_k = L_k^-1 nu_k)
   are, for a filter whose model and noise fit the log, white with unit variance. Per
   channel, the mean of e^2 (1 expected) and the Ljung-Box statistic over :data:`LAGS`
   lags (chi-square with LAGS degrees of freedom); a channel is white when its p-value is
   at least :data:`ALPHA`.
3. What the log determines (:mod:`sbr_codegen.studies.identify`): of the rider at the
   EKF's final estimate, or of the constants asked for by a batch fit; and for each that
   it cannot, the manoeuvre that would excite it (:func:`advice`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import gammaincc

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.logfile import Log, LogError
from sbr_codegen.runtime.manifest import ESTIMATED_NAMES, STATE_NAMES
from sbr_codegen.runtime.replay import Pass, ekf_pass
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.sensors import sensor_set
from sbr_codegen.studies import identify

#: The relative step of :func:`_excited`'s central differences of the dynamics: they are
#: smooth in the constants, and 1e-5 keeps the truncation error (1e-10) and the rounding
#: (1e-16 of x_dot, over 2e-5) both below 1e-8 of the derivative.
STEP = 1e-5
#: Lags of the whiteness test: 20 samples (20 ms at 1 kHz) cover the filter's fastest
#: error dynamics, where a wrong model leaves correlated innovations first.
LAGS = 20
#: The test's level: a channel is called coloured when its Ljung-Box p-value is below 1 %.
ALPHA = 0.01
#: A log "stands still" when the RMS of the estimated pitch rate [rad/s], speed [m/s] and
#: yaw rate [rad/s] are all below this: a hundredth of the [lqr] maxima of a manoeuvre
#: (0.5 rad/s, 0.5 m/s, 0.5 rad/s), the jitter of a robot balancing in place.
STILL = 5e-3
#: The manoeuvres the advice chooses between: the states (at their [lqr] maxima) and the
#: input (at its maximum) that each sets.
MANOEUVRES = {"pitch": (("theta_p", "theta_p_dot", "x_wm_dot"), "v_theta"),
              "turn": (("delta_dot",), "v_delta")}
SAY = {"pitch": "a pitch manoeuvre (steps of v_theta: forward, then back)",
       "turn": "a turn (steps of v_delta: left, then right)"}


@dataclass(frozen=True)
class Channel:
    """The whiteness of one channel's normalised innovations.

    Parameters
    ----------
    name : str
        The channel.
    used : int
        Readings that updated the estimate.
    mean_square : float
        The mean of e^2 (1 for a right noise model).
    ljung_box : float
        The Ljung-Box statistic over LAGS lags.
    p_value : float
        Its chi-square p-value.
    """

    name: str
    used: int
    mean_square: float
    ljung_box: float
    p_value: float

    @property
    def white(self) -> bool:
        """Whether the test accepts whiteness at level ALPHA."""
        return self.p_value >= ALPHA


@dataclass(frozen=True)
class Replay:
    """The whole replay of one log.

    Parameters
    ----------
    log : Log
        The log.
    ekf : Pass
        The EKF pass (estimating the rider, the scenario's constants).
    whiteness : tuple of Channel
        Per channel.
    motion : dict of str to float
        The RMS of the estimated pitch rate, speed and yaw rate.
    information : Information
        What the log determines of the rider (at the EKF's final estimate) or, with a fit,
        of the fitted constants (at the fit).
    advice : tuple of str
        For what the log cannot determine, the manoeuvre that would.
    fit : Fit or None
        The batch fit (``--fit``).
    """

    log: Log
    ekf: Pass
    whiteness: tuple[Channel, ...]
    motion: dict[str, float]
    information: identify.Information
    advice: tuple[str, ...]
    fit: identify.Fit | None

    @property
    def predicted(self) -> np.ndarray:
        """The channels the EKF predicted (z - innovation where used, NaN elsewhere)."""
        e = self.ekf
        return np.where(e.used, e.z, np.nan) - e.innovation


def whiteness(names: Sequence[str], e: np.ndarray, used: np.ndarray) -> tuple[Channel, ...]:
    """The whiteness test of each channel (module docstring).

    Parameters
    ----------
    names : sequence of str
        The channels.
    e : numpy.ndarray, shape (rows, m)
        Normalised innovations.
    used : numpy.ndarray of bool, shape (rows, m)
        Where they exist.

    Returns
    -------
    tuple of Channel
        One per channel.
    """
    out = []
    for j, name in enumerate(names):
        x = e[used[:, j], j]
        n = len(x)
        if n <= LAGS + 1:
            out.append(Channel(name, n, float(np.mean(x ** 2)) if n else 0.0, 0.0, 1.0))
            continue
        c = x - x.mean()
        den = float(c @ c) or 1.0
        rho = np.array([c[:-k] @ c[k:] / den for k in range(1, LAGS + 1)])
        q = float(n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, LAGS + 1))))
        p = float(gammaincc(LAGS / 2, q / 2))  # the chi-square survival function at q
        out.append(Channel(name, n, float(np.mean(x ** 2)), q, p))
    return tuple(out)


def _excited(sc: Scenario, name: str, manoeuvre: str) -> float:
    """How strongly a manoeuvre's accelerations depend on ``name`` (relative change of the
    constant, each acceleration per its rate's [lqr] maximum), by central differences of
    the generated dynamics at the manoeuvre's state and input."""
    states, inp = MANOEUVRES[manoeuvre]
    x, u = np.zeros(len(STATE_NAMES)), np.zeros(2)
    for s in states:
        x[STATE_NAMES.index(s)] = getattr(sc.lqr, f"max_{s}")
    u[g.INPUT_NAMES.index(inp)] = getattr(sc.lqr, f"max_{inp}")
    p, i = sc.plant_params(), g.PARAM_NAMES.index(name)
    step = STEP * (abs(p[i]) or 1.0)
    hi, lo = p.copy(), p.copy()
    hi[i] += step
    lo[i] -= step
    d = (g.dynamics(x, u, hi, np.zeros(3)) - g.dynamics(x, u, lo, np.zeros(3))) / (2 * step)
    rates = ("theta_p_dot", "x_wm_dot", "delta_dot")
    scale = np.array([getattr(sc.lqr, f"max_{r}") for r in rates])
    return float(np.abs(d[[STATE_NAMES.index(r) for r in rates]] / scale).sum()
                 * (abs(p[i]) or 1.0))


def advice(sc: Scenario, info: identify.Information, motion: dict[str, float]) -> tuple[str, ...]:
    """For each constant the log cannot identify, the manoeuvre whose accelerations depend
    on it most (:data:`MANOEUVRES`), in one sentence.

    Parameters
    ----------
    sc : Scenario
        The robot (its [lqr] maxima scale the manoeuvres).
    info : Information
        What the log determines.
    motion : dict of str to float
        The log's motion (RMS rates).

    Returns
    -------
    tuple of str
        One sentence per manoeuvre wanted (empty: everything identified).
    """
    lacking = [n for n in info.names if not info.identified(n)]
    if not lacking:
        return ()
    still = all(v < STILL for v in motion.values())
    by: dict[str, list[str]] = {}
    for n in lacking:
        best = max(MANOEUVRES, key=lambda m: _excited(sc, n, m))
        by.setdefault(best, []).append(n)
    head = "the robot stands still in this log" if still else "this log does not excite them"
    return tuple(f"{head}: {' and '.join(ns)} {'is' if len(ns) == 1 else 'are'} not "
                 f"identifiable; {SAY[m]} would make {'it' if len(ns) == 1 else 'them'} so"
                 for m, ns in by.items())


def replay(log: Log, sc: Scenario, fit: Sequence[str] | None = None,
           tick: Callable[[], None] | None = None) -> Replay:
    """Replay ``log`` with the robot of ``sc`` (module docstring).

    Parameters
    ----------
    log : Log
        The log.
    sc : Scenario
        The robot's settings.
    fit : sequence of str, optional
        Constants to fit in batch (``--fit``).
    tick : callable, optional
        Called after every EKF pass.

    Returns
    -------
    Replay
        Estimates, whiteness, identifiability, advice, the fit.
    """
    ps = ekf_pass(log, sc)
    if ps.rows < 2:
        raise LogError(f"{log.source}: the EKF's estimate is not finite at row "
                       f"{ps.rows + 2}: the readings are far outside what the model can "
                       "follow (check the units of the channels)")
    if tick:
        tick()
    rms = {n: float(np.sqrt(np.mean(ps.xa[:, STATE_NAMES.index(n)] ** 2)))
           for n in ("theta_p_dot", "x_wm_dot", "delta_dot")}
    found = identify.fit(log, sc, fit, tick) if fit else None
    info = found.information if found else identify.information(
        log, sc, ESTIMATED_NAMES, np.maximum(ps.xa[-1, len(STATE_NAMES):][:2], 0.0), tick)
    white = whiteness(sensor_set(log.sensors).channels, ps.whitened(), ps.used)
    return Replay(log, ps, white, rms, info, advice(sc, info, rms), found)

