"""Batch identification of the robot's constants from a log, and what the log can determine.

The prediction-error method with the EKF as the predictor: for constants theta (any rows
of the symbols table, the rider's M_R and L_r included), the residuals are the whitened
innovations e_k = L_k^-1 nu_k of an EKF pass with theta set (L_k L_k^T = S_k, the
innovation's covariance of :mod:`sbr_codegen.runtime.replay`; the rider is a constant
here, fitted or held at the scenario's ``[rider]`` (the rider aboard, as far as known),
never estimated by the filter: an EKF that re-estimated it would absorb the other
constants' errors); at the true theta they are white with unit variance, so minimising
sum |e_k|^2 (scipy's ``least_squares``) is the maximum-likelihood fit for a fixed S.
One compiled pass (:func:`sbr_codegen.runtime.replay.tangent_pass`) returns the residuals
and their exact Jacobian de_k/dtheta: the generated forward sensitivities of every EKF
step (``codegen/replay_functions.py``: the tangents of xa, P and so of S_k and nu_k,
through the generated F, dPhi/dp, H and dh/dp) carried along the log, one direction per
constant; here in units of each constant's nominal value. A step of the fit costs one
such pass (tests/test_replay_jacobian.py checks the Jacobian against central
differences of the pass).

The standard errors are s sqrt(diag((J^T J)^-1)), s^2 = sum e^2 / (N - n) (1 when the
filter's noise model is right; larger when the log is noisier than it says). A direction
of the constants (an eigenvector of J^T J) is *undeterminable* when its standard error
exceeds :data:`UNDETERMINED`; a constant is *identified* when its own relative standard
error is at most :data:`IDENTIFIED`. :func:`information` gives the same analysis at given
values without fitting (``replay`` without ``--fit`` asks it about the rider).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from sbr_codegen.runtime import limits
from sbr_codegen.runtime.logfile import Log
from sbr_codegen.runtime.manifest import MANIFEST, PARAM_NAMES
from sbr_codegen.runtime.replay import tangent_pass
from sbr_codegen.runtime.scenario import Scenario, ScenarioError

#: A constant is identified when its standard error is at most this share of its value: its
#: 2-sigma band then within +-20 %, the paper's own scale of parameter uncertainty (its
#: +-30 % initial rider error, [ekf] P0).
IDENTIFIED = 0.1
#: A direction of the constants is undeterminable when moving along it by its standard
#: error changes them by more than half their values: the log cannot tell the constants
#: from half or one and a half times themselves along it.
UNDETERMINED = 0.5
#: A positive constant's lower bound, relative to its nominal value (a physical constant
#: a million times smaller than the robot's is no longer the same robot).
TINY = 1e-6
#: least_squares's evaluations at most (each one pass with its Jacobian).
MAX_ITERATIONS = 20
#: Passes of one fit at most (the evaluations and the final one), each carrying a tangent
#: per constant.
PASSES = MAX_ITERATIONS + 1
#: A pass with n tangents costs about 2 n passes without, for the limits' estimate: each
#: direction's generated step computes the step too (measured on the bench's log: 0.29 s
#: for one tangent, 1.15 s for four, against 0.16 s for the pass without).
PASS_COST_PER_TANGENT = 2


@dataclass(frozen=True)
class Direction:
    """An undeterminable direction: relative changes of the constants the log cannot see.

    Parameters
    ----------
    components : dict of str to float
        Constant -> component of the unit vector (relative units).
    se : float
        The standard error along it, relative.
    """

    components: dict[str, float]
    se: float


@dataclass(frozen=True)
class Information:
    """What a log determines of some constants, at given values.

    Parameters
    ----------
    names : tuple of str
        The constants.
    values : numpy.ndarray
        Their values.
    se : numpy.ndarray
        Their standard errors (absolute; inf along a direction the log never excites).
    correlation : numpy.ndarray
        The correlation matrix of the estimates.
    undeterminable : tuple of Direction
        The directions the log cannot determine.
    scale : float
        s, the residuals' RMS (1 for a filter whose noise model fits the log).
    residuals : int
        N, the whitened innovations used.
    """

    names: tuple[str, ...]
    values: np.ndarray
    se: np.ndarray
    correlation: np.ndarray
    undeterminable: tuple[Direction, ...]
    scale: float
    residuals: int

    def identified(self, name: str) -> bool:
        """Whether ``name``'s relative standard error is at most :data:`IDENTIFIED`."""
        i = self.names.index(name)
        return bool(self.se[i] <= IDENTIFIED * abs(self.values[i]))


@dataclass(frozen=True)
class Fit:
    """A batch fit: the estimates, what they are worth, how it went.

    Parameters
    ----------
    start : numpy.ndarray
        The values it started from (the robot's).
    information : Information
        The estimates (its values) and their uncertainty.
    passes : int
        EKF passes over the log.
    converged : bool
        Whether least_squares met its tolerance (else it stopped at MAX_ITERATIONS).
    """

    start: np.ndarray
    information: Information
    passes: int
    converged: bool


def fittable(names: Sequence[str]) -> tuple[str, ...]:
    """The constants asked for, checked: rows of the table, each once.

    Parameters
    ----------
    names : sequence of str
        The names (``--fit M_R,L_r,K_m``).

    Returns
    -------
    tuple of str
        The same (ScenarioError, one line naming the first bad one and the allowed ones).
    """
    allowed = [n for n in PARAM_NAMES if n != "g"]
    for n in names:
        if n not in allowed:
            raise ScenarioError(f"--fit: {n!r} is not a constant of the model; allowed: "
                                f"{', '.join(allowed)}")
    if len(set(names)) != len(names) or not names:
        raise ScenarioError("--fit: expected distinct constants, e.g. M_R,L_r,K_m,J_v")
    return tuple(names)


class _Residuals:
    """theta (relative to ``base``) -> the whitened innovations of one EKF pass and their
    Jacobian (from the same pass, kept for the ``jac`` call at the same theta)."""

    def __init__(self, log: Log, sc: Scenario, names: tuple[str, ...], base: np.ndarray,
                 tick: Callable[[], None] | None):
        self.log, self.sc, self.names, self.base, self.tick = log, sc, names, base, tick
        self.index = [PARAM_NAMES.index(n) for n in names]
        self.p0 = sc.plant_params()
        self.passes = 0
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._last is not None and np.array_equal(self._last[0], x):
            return self._last[1], self._last[2]
        p = self.p0.copy()
        p[self.index] = x * self.base
        e, de, rows = tangent_pass(self.log, self.sc, p, self.names)
        self.passes += 1
        if self.tick:
            self.tick()
        size = len(self.log.t) * self.log.z.shape[1]
        e, J = e.reshape(-1), de.reshape(-1, len(self.names)) * self.base
        if rows < len(self.log.t) or not (np.isfinite(e).all() and np.isfinite(J).all()):
            e, J = np.full(size, 1e6), np.zeros((size, len(self.names)))  # diverged: far off
        self._last = (x.copy(), e, J)
        return e, J

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self._evaluate(x)[0]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self._evaluate(x)[1]


def _information(names: tuple[str, ...], values: np.ndarray, base: np.ndarray,
                 e: np.ndarray, J: np.ndarray) -> Information:
    """The standard errors, correlations and undeterminable directions (module docstring)
    from the residuals and their Jacobian in units of ``base``."""
    n_res = max(int(np.count_nonzero(e)), len(names) + 1)  # skipped readings are 0
    scale = float(np.sqrt(np.sum(e ** 2) / (n_res - len(names))))
    lam, V = np.linalg.eigh(J.T @ J)
    with np.errstate(divide="ignore", invalid="ignore"):  # a log that never moves: 0 / 0
        se_dir = scale / np.sqrt(np.maximum(lam, 0.0))  # inf along a direction never seen
    flat = tuple(Direction({n: float(v) for n, v in zip(names, V[:, k], strict=True)},
                           float(se_dir[k]))
                 for k in range(len(lam)) if not se_dir[k] <= UNDETERMINED)
    with np.errstate(invalid="ignore"):
        cov = (V * se_dir ** 2) @ V.T
        rel = np.sqrt(np.diag(cov))
        corr = cov / np.outer(rel, rel)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    se = np.where(np.isfinite(rel), rel * np.abs(base), np.inf)
    return Information(names, values, se, corr, flat, scale, n_res)


def information(log: Log, sc: Scenario, names: Sequence[str],
                values: np.ndarray | None = None,
                tick: Callable[[], None] | None = None) -> Information:
    """What ``log`` determines of ``names`` at ``values`` (default the robot's), without
    fitting: one EKF pass with its Jacobian.

    Parameters
    ----------
    log : Log
        The log.
    sc : Scenario
        The robot's settings.
    names : sequence of str
        The constants.
    values : numpy.ndarray, optional
        Their values (default the scenario's: ``sc.plant_params()``, its ``[rider]``).
    tick : callable, optional
        Called after every pass (a progress bar).

    Returns
    -------
    Information
        Standard errors, correlations, undeterminable directions.
    """
    names = fittable(list(names))
    base = sc.plant_params()[[PARAM_NAMES.index(n) for n in names]] if values is None \
        else np.asarray(values, float)
    limits.check(limits.log_pass(sc, len(log.t), 3 + log.z.shape[1],
                                 PASS_COST_PER_TANGENT * len(names)),
                 sc.limits, log.source, "split the log")
    r = _Residuals(log, sc, names, np.where(base != 0, base, 1.0), tick)
    x = np.where(base != 0, 1.0, 0.0)
    b = np.where(base != 0, base, 1.0)
    return _information(names, base, b, r(x), r.jacobian(x))


def fit(log: Log, sc: Scenario, names: Sequence[str],
        tick: Callable[[], None] | None = None) -> Fit:
    """Fit ``names`` to ``log`` from the robot's values (module docstring).

    Parameters
    ----------
    log : Log
        The log.
    sc : Scenario
        The robot's settings (the starting values: ``sc.plant_params()``, the robot with
        its ``[rider]``).
    names : sequence of str
        The constants (:func:`fittable`).
    tick : callable, optional
        Called after every pass.

    Returns
    -------
    Fit
        The estimates with their standard errors.
    """
    names = fittable(list(names))
    start = sc.plant_params()[[PARAM_NAMES.index(n) for n in names]]
    limits.check(limits.log_pass(sc, len(log.t), 3 + log.z.shape[1],
                                 PASSES * PASS_COST_PER_TANGENT * len(names)),
                 sc.limits, log.source, "split the log or fit fewer constants")
    base = np.where(start != 0, start, 1.0)
    r = _Residuals(log, sc, names, base, tick)
    signs = [MANIFEST["param_signs"][PARAM_NAMES.index(n)] for n in names]
    lower = [0.0 if s == "nonnegative" else TINY if s == "positive" else -np.inf for s in signs]
    res = least_squares(r, np.where(start != 0, 1.0, 0.0), jac=r.jacobian,
                        bounds=(lower, np.inf), method="trf", x_scale=1.0,
                        max_nfev=MAX_ITERATIONS)
    values = res.x * base
    info = _information(names, values, base, r(res.x), r.jacobian(res.x))
    return Fit(start, info, r.passes, bool(res.status > 0))
