"""Closed-loop metrics of one run (paper Results, Tables 1-7; the ESMC-vs-SMC rows of
Tables 1-6 are :mod:`sbr_codegen.runtime.comparison`).

Inputs are NumPy arrays sampled at the controller rate: ``t`` (N,) seconds from 0 with a
uniform step; ``x`` (N, 6) with columns ``theta_p, theta_p_dot, x_wm, x_wm_dot, delta,
delta_dot``; ``v_theta`` (N,) pitch voltage; ``delta_d`` (N,) yaw reference. A run that fell
ends at the fall and never contains NaN. Every function is pure and returns plain Python
``float`` / ``bool`` / ``None`` -- never NaN or an infinity, constant, zero, empty and
huge signals included: a metric that cannot be computed (no sample, a fallen run, a zero
truth, a float overflow) is None, and each dict of metrics says why under
``"null_reasons"`` (metric -> reason). Times are sample times (no interpolation between
samples), so a time is late by less than one step compared with the continuous crossing.
"""

from __future__ import annotations

import math

import numpy as np

from sbr_codegen.runtime.manifest import NX, STATE_NAMES

#: The columns of the states the metrics read, by their names in the manifest.
THETA_P, THETA_P_DOT, X_WM, X_WM_DOT, DELTA, DELTA_DOT = (STATE_NAMES.index(n) for n in (
    "theta_p", "theta_p_dot", "x_wm", "x_wm_dot", "delta", "delta_dot"))


NO_SAMPLE = "no completed period (the run fell during its first)"
OVERFLOW = "not a finite number (overflows a double)"
SUMMARY_ONLY = "a summary-only run keeps no time series"
FELL = "the run fell (it has no settled or steady state)"
UPRIGHT = "the run did not fall"


def with_reasons(values: dict, reasons: dict[str, str]) -> dict:
    """``values`` with non-finite floats replaced by None, and the reason of each None.

    Parameters
    ----------
    values : dict
        Metric -> float, bool or None.
    reasons : dict of str to str
        Metric -> why it is None, for every metric that may be.

    Returns
    -------
    dict
        The values and ``"null_reasons"`` (metric -> reason of each None).
    """
    out, why = {}, {}
    for key, v in values.items():
        if isinstance(v, float) and not math.isfinite(v):
            v, why[key] = None, OVERFLOW
        elif v is None:
            why[key] = reasons[key]
        out[key] = v
    out["null_reasons"] = why
    return out


def _rms(v: np.ndarray) -> float:
    """sqrt(mean(v**2)) without overflow for huge samples."""
    big = float(np.abs(v).max())
    return big * float(np.sqrt(np.mean((v / big) ** 2))) if big > 0 else 0.0


def settling_time(t: np.ndarray, y: np.ndarray, band: float) -> float | None:
    """First sample time ``t[k]`` such that ``|y[j]| <= band`` for every ``j >= k``.

    Parameters
    ----------
    t, y : numpy.ndarray, shape (N,)
        Sample times [s] and an error signal (a non-finite sample is outside).
    band : float
        The band's half-width (the edge is inside).

    Returns
    -------
    float or None
        ``t[0]`` if ``y`` is in the band throughout; None if the last sample is outside it
        (or ``y`` is empty).
    """
    inside = np.abs(np.asarray(y, dtype=float)) <= band  # NaN compares False: outside
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(np.asarray(t, dtype=float)[k])


def run_metrics(
    t: np.ndarray,
    x: np.ndarray,
    v_theta: np.ndarray,
    delta_d: np.ndarray,
    fell_at: float | None,
    *,
    settle_band: float,
    skip: float = 1.0,
    theta_d: np.ndarray | float = 0.0,
) -> dict[str, float | bool | None]:
    """Metrics of one closed-loop run; keys and definitions (the pitch error is
    theta_p - theta_d, the pitch reference: 0 in the paper, the slope's equilibrium pitch on
    a slope):

    - ``fell`` ``fell_at is not None``; ``fell_at`` as given (float or None).
    - ``max_abs_theta_after_skip`` max abs(theta_p - theta_d) over samples with
      ``t >= skip`` (None if there are none, e.g. the run fell before ``skip``).
    - ``settling_time`` ``settling_time(t, theta_p - theta_d, settle_band)``; None if the
      run fell.
    - ``steady_state_error`` mean abs(theta_p - theta_d) over the last 10 % of the run, i.e.
      samples with ``t >= t_end - 0.1 (t_end - t_0)`` (always at least the last sample);
      None if it fell (a fallen run has no steady state).
    - ``x_wm_end`` x_wm at the last sample; ``max_abs_x_wm_dot`` max abs(x_wm_dot).
    - ``max_delta_tracking_error`` max abs(delta - delta_d).
    - ``v_theta_initial`` v_theta[0]; ``max_abs_v_theta`` max abs(v_theta).
    - ``rms_v_theta`` sqrt(mean(v_theta**2)) over the samples (uniform step, so the sample
      mean is the time mean up to one sample).
    - ``chattering`` total variation per second, ``sum(abs(diff(v_theta))) / (t_end - t_0)``
      [V/s]; 0 for a single-sample run. A square wave of amplitude A (+-A) and frequency f
      gives 4 A f.

    With no sample (N = 0: the run fell during its first period) every metric but
    ``fell`` and ``fell_at`` is None.

    Parameters
    ----------
    t, x, v_theta, delta_d : numpy.ndarray
        Times (N,) [s], states (N, 6), pitch voltage (N,) [V], yaw reference (N,) [rad].
    fell_at : float or None
        When the run fell (None: it did not).
    settle_band, skip : float
        The settling band of theta_p [rad]; the start of the "after skip" maximum [s].
    theta_d : numpy.ndarray or float
        The pitch reference (N,) or a constant [rad] (0: the paper's).

    Returns
    -------
    dict
        The metrics above and ``"null_reasons"`` (:func:`with_reasons`).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float).reshape(-1, NX)
    v = np.asarray(v_theta, dtype=float)
    fell = fell_at is not None
    values = {"fell": fell, "fell_at": None if fell_at is None else float(fell_at)}
    reasons = {"fell_at": UPRIGHT}
    if t.size == 0:
        keys = ("max_abs_theta_after_skip", "settling_time", "steady_state_error", "x_wm_end",
                "max_abs_x_wm_dot", "max_delta_tracking_error", "v_theta_initial",
                "max_abs_v_theta", "rms_v_theta", "chattering")
        return with_reasons({**values, **dict.fromkeys(keys)},
                             {**reasons, **dict.fromkeys(keys, NO_SAMPLE)})
    theta = x[:, THETA_P] - np.asarray(theta_d, dtype=float)
    after = np.abs(theta[t >= skip])
    duration = float(t[-1] - t[0])
    tail = np.abs(theta[t >= t[-1] - 0.1 * duration])
    with np.errstate(over="ignore", invalid="ignore"):  # overflow -> None below
        values |= {
            "max_abs_theta_after_skip": float(after.max()) if after.size else None,
            "settling_time": None if fell else settling_time(t, theta, settle_band),
            "steady_state_error": None if fell else float(tail.mean()),
            "x_wm_end": float(x[-1, X_WM]),
            "max_abs_x_wm_dot": float(np.abs(x[:, X_WM_DOT]).max()),
            "max_delta_tracking_error": float(
                np.abs(x[:, DELTA] - np.asarray(delta_d, dtype=float)).max()
            ),
            "v_theta_initial": float(v[0]),
            "max_abs_v_theta": float(np.abs(v).max()),
            "rms_v_theta": _rms(v),
            "chattering": float(np.abs(np.diff(v)).sum() / duration) if duration > 0 else 0.0,
        }
    reasons |= {"max_abs_theta_after_skip": f"no sample at t >= skip = {skip:g} s",
                "settling_time": FELL if fell else _outside(settle_band),
                "steady_state_error": FELL}
    return with_reasons(values, reasons)


def _outside(band: float) -> str:
    return f"theta_P is outside the band {band:g} rad at the end"


def summary_metrics(s: dict[str, float], fell_at: float | None, *, Ts: float,
                    settle_band: float, skip: float) -> dict:
    """The metrics of :func:`run_metrics` that a rollout's online summary gives
    (``sim.summarize``: periods done, last period outside the band, max abs(v_theta), max
    abs(theta_p) at ``t >= skip``, final x_wm); the others need the time series: None.

    The summary sees the state before each period, the one it fell from included, so a
    settling time is ``(last outside + 1) Ts`` (None if it fell or ends outside).

    Parameters
    ----------
    s : dict of str to float
        The rollout's summary (:func:`sbr_codegen.runtime.sim.summarize`).
    fell_at : float or None
        When the run fell (None: it did not).
    Ts, settle_band, skip : float
        The sampling time [s], the settling band [rad], the "after skip" start [s].

    Returns
    -------
    dict
        The keys of :func:`run_metrics` and ``"null_reasons"``.
    """
    done, fell, last = int(s["steps_done"]), fell_at is not None, s["last_outside_band"]
    seen = done if fell else done - 1  # the last period whose state the summary saw
    values = {"fell": fell, "fell_at": fell_at,
              "max_abs_theta_after_skip": s["max_abs_theta_after_skip"]
              if seen * Ts >= skip else None,
              "settling_time": None if fell or last >= done else (last + 1) * Ts,
              "steady_state_error": None, "x_wm_end": s["x_wm_end"], "max_abs_x_wm_dot": None,
              "max_delta_tracking_error": None, "v_theta_initial": None,
              "max_abs_v_theta": s["max_abs_v_theta"] if done else None, "rms_v_theta": None,
              "chattering": None}
    reasons = dict.fromkeys(values, SUMMARY_ONLY) | {
        "fell_at": UPRIGHT, "max_abs_theta_after_skip": f"no sample at t >= skip = {skip:g} s",
        "settling_time": FELL if fell else _outside(settle_band),
        "max_abs_v_theta": NO_SAMPLE}
    return with_reasons(values, reasons)


def _pct_key(tol: float) -> str:
    return f"time_within_{100 * tol:g}pct"


def ekf_metrics(
    t: np.ndarray,
    estimate: np.ndarray,
    truth: float,
    *,
    tolerances: tuple[float, ...] = (0.04, 0.01),
) -> dict[str, float | None]:
    """Convergence of a parameter estimate towards its true value; ``e = estimate - truth``.

    - ``time_within_<pct>pct`` for each ``tol`` (0.04 -> ``time_within_4pct``):
      ``settling_time(t, e, tol * scale)``, the first time after which
      ``|e| <= tol * scale`` holds to the end (None if never). ``scale = |truth|``, except
      at ``truth == 0`` where a band relative to the truth is empty and meaningless, so
      ``scale = |e[0]|`` (the band is then a fraction of the initial error).
    - ``overshoot_pct`` how far ``e`` goes past zero to the side opposite ``e[0]``, as % of
      ``|e[0]|``: ``100 max(0, max(-sign(e0) e)) / |e0|``; 0 if it never crosses; None if
      ``e[0] == 0`` (no side to overshoot to). This covers the paper's "undershoot" too.
    - ``overshoot_pct_of_truth`` the same excursion as % of ``|truth|`` (None at truth 0);
      the paper's "overshoot of 6 %" does not say which reference it uses.
    - ``final_error`` ``e[-1]``; ``final_error_pct`` ``100 e[-1] / |truth|`` (None at 0).

    Parameters
    ----------
    t, estimate : numpy.ndarray, shape (N,)
        Sample times [s] and the estimate of one parameter.
    truth : float
        Its true value.
    tolerances : tuple of float, optional
        The bands of the ``time_within_<pct>pct`` keys, as fractions.

    Returns
    -------
    dict
        The metrics above and ``"null_reasons"``.
    """
    est = np.asarray(estimate, dtype=float)
    truth = float(truth)
    keys = [*map(_pct_key, tolerances), "overshoot_pct", "overshoot_pct_of_truth",
            "final_error", "final_error_pct"]
    if est.size == 0:
        return with_reasons(dict.fromkeys(keys), dict.fromkeys(keys, "no estimate"))
    with np.errstate(over="ignore", invalid="ignore"):  # overflow -> None below
        e = est - truth
        e0 = float(e[0])
        scale = abs(truth) if truth != 0 else abs(e0)
        out: dict[str, float | None] = {
            _pct_key(tol): settling_time(t, e, tol * scale) for tol in tolerances
        }
        excursion = max(0.0, float(np.max(-np.sign(e0) * e))) if e0 != 0 else 0.0
        out["overshoot_pct"] = 100.0 * excursion / abs(e0) if e0 != 0 else None
        out["overshoot_pct_of_truth"] = (
            100.0 * excursion / abs(truth) if truth != 0 and e0 != 0 else None
        )
        out["final_error"] = float(e[-1])
        out["final_error_pct"] = 100.0 * float(e[-1]) / abs(truth) if truth != 0 else None
    starts = "the estimate starts at the truth (no side to overshoot to)"
    of = "its initial error" if truth == 0 else "the truth"
    reasons = {_pct_key(tol): f"the estimate does not stay within {100 * tol:g} % of {of} "
               "until the end" for tol in tolerances}
    reasons |= {"overshoot_pct": starts,
                "overshoot_pct_of_truth": "the truth is 0" if truth == 0 else starts,
                "final_error_pct": "the truth is 0"}
    return with_reasons(out, reasons)


def estimate_fraction_at(
    t: np.ndarray, estimate: np.ndarray, truth: float, when: float
) -> float | None:
    """``estimate(when) / truth`` (a fraction: 0.96 means "96 % of M_R at 0.5 s").

    Parameters
    ----------
    t, estimate : numpy.ndarray, shape (N,)
        Sample times [s] and the estimate (linearly interpolated between samples).
    truth, when : float
        The true value and the time [s].

    Returns
    -------
    float or None
        None if ``truth == 0``, if ``when`` lies outside ``[t[0], t[-1]]`` or if the
        fraction overflows a double.
    """
    t = np.asarray(t, dtype=float)
    if truth == 0 or t.size == 0 or not t[0] <= when <= t[-1]:
        return None
    with np.errstate(over="ignore", invalid="ignore"):  # overflow -> None below
        f = float(np.interp(when, t, np.asarray(estimate, dtype=float)) / truth)
    return f if math.isfinite(f) else None


def oscillation_end(t: np.ndarray, v: np.ndarray, gap: int = 3) -> float:
    """When the initial oscillation of ``v`` has stopped (Case 6: "oscillations come to a
    halt after 0.01 seconds"): the local extrema of v from the first sample on belong to
    one oscillation while each follows the previous within ``gap`` samples.

    Parameters
    ----------
    t, v : numpy.ndarray, shape (N,)
        Sample times [s] and the signal.
    gap : int, optional
        The most samples between two extrema of one oscillation.

    Returns
    -------
    float
        The sample after the oscillation's last extremum (``t[1]`` if v does not oscillate).
    """
    d = np.sign(np.diff(np.asarray(v, dtype=float)))
    extrema = np.r_[0, np.flatnonzero(d[1:] * d[:-1] < 0) + 1]
    k = 0
    while k + 1 < extrema.size and extrema[k + 1] - extrema[k] <= gap:
        k += 1
    return float(np.asarray(t, dtype=float)[min(extrema[k] + 1, len(t) - 1)])


def undershoot(theta: np.ndarray, theta_dot0: float) -> float:
    """How far theta goes to the side opposite its initial tilt (opposite its initial
    rate when it starts upright): Table 7's "undershoot".

    Parameters
    ----------
    theta : numpy.ndarray
        The pitch angle [rad].
    theta_dot0 : float
        The initial pitch rate [rad/s].

    Returns
    -------
    float
        The largest excursion to that side [rad]; 0 if it never goes there.
    """
    theta = np.asarray(theta, dtype=float)
    side = np.sign(theta[0]) if theta[0] != 0 else np.sign(theta_dot0)
    return max(0.0, float(np.max(-side * theta))) if side != 0 else 0.0
