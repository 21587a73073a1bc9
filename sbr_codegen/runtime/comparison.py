"""The paper's "maximum difference between ESMC and SMC" rows (Tables 1-6) and the held
voltage difference of Table 5, from two runs on the same time grid.

Each run is a dict with ``"t"`` (N,), ``"x"`` (N, 6), ``"v_theta"`` (N,), as in
:mod:`sbr_codegen.runtime.metrics`; like every metric there, a row that cannot be computed
is None with its reason under ``"null_reasons"``, never NaN or an infinity.
"""

from __future__ import annotations

import math

import numpy as np

from sbr_codegen.runtime.metrics import DELTA, THETA_P, X_WM, X_WM_DOT, with_reasons

#: Rows of the paper's Tables 1-6, in order: (key in ``comparison_rows``, label, unit).
COMPARISON_ROWS: list[tuple[str, str, str]] = [
    ("max_theta_p_difference", "Max theta_P difference", "rad"),
    ("max_delta_difference", "Max delta difference", "rad"),
    ("x_wm_difference_at_end", "Difference in x_wm after 1 min", "m"),
    ("max_x_wm_dot_difference", "Max difference in velocity x_wm_dot", "m/s"),
    ("initial_v_theta_difference", "Initial v_theta difference", "V"),
]

NO_COMMON = "a run fell during its first period: no common samples"


def _common(esmc: dict[str, np.ndarray], smc: dict[str, np.ndarray]) -> int:
    """The number of common samples (0 if a run has none); ValueError on different grids."""
    n = min(len(esmc["t"]), len(smc["t"]))
    if not np.allclose(esmc["t"][:n], smc["t"][:n], rtol=0.0, atol=1e-9):
        raise ValueError("ESMC and SMC runs are not sampled on the same time grid")
    return n


def comparison_rows(
    esmc: dict[str, np.ndarray], smc: dict[str, np.ndarray]
) -> dict[str, float]:
    """The paper's "maximum difference between ESMC and SMC" rows (Tables 1-6).

    Each run is a dict with ``"t"`` (N,), ``"x"`` (N, 6), ``"v_theta"`` (N,). Both must be
    sampled on the same grid from the same start (else ValueError). If one run fell earlier
    (shorter arrays), every row is computed over the common span only, i.e. the first
    ``n = min(N_E, N_S)`` samples, and "end" means the last common sample ``n - 1``.

    - ``max_theta_p_difference`` the largest abs(theta_E - theta_S);
      ``max_delta_difference`` likewise for delta, ``max_x_wm_dot_difference`` for x_wm_dot.
    - ``x_wm_difference_at_end`` abs(x_wm_E - x_wm_S) at the end ("after 1 min").
    - ``initial_v_theta_difference`` abs(v_E[0] - v_S[0]).

    Every row is None when there is no common sample (a run fell during its first period).

    Parameters
    ----------
    esmc, smc : dict of str to numpy.ndarray
        The two runs.

    Returns
    -------
    dict
        The rows above and ``"null_reasons"``.
    """
    n = _common(esmc, smc)
    keys = [k for k, _, _ in COMPARISON_ROWS]
    if n == 0:
        return with_reasons(dict.fromkeys(keys), dict.fromkeys(keys, NO_COMMON))
    xe = np.asarray(esmc["x"], dtype=float)[:n]
    xs = np.asarray(smc["x"], dtype=float)[:n]
    with np.errstate(over="ignore", invalid="ignore"):  # overflow -> None below
        d = np.abs(xe - xs)
        ve, vs = float(esmc["v_theta"][0]), float(smc["v_theta"][0])
        rows = {
            "max_theta_p_difference": float(d[:, THETA_P].max()),
            "max_delta_difference": float(d[:, DELTA].max()),
            "x_wm_difference_at_end": float(d[-1, X_WM]),
            "max_x_wm_dot_difference": float(d[:, X_WM_DOT].max()),
            "initial_v_theta_difference": abs(ve - vs),
        }
    return with_reasons(rows, {})


def held_value_at(t: np.ndarray, u: np.ndarray, when: float) -> float | None:
    """u(when) of a signal held over each step (u[k] on [t_k, t_k+1), as the controller's
    voltages are).

    Parameters
    ----------
    t, u : numpy.ndarray
        Uniform sample times [s] and the held values (one a step).
    when : float
        The time [s].

    Returns
    -------
    float or None
        None outside ``[t[0], t[0] + len(u) Ts)``.
    """
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
    if len(u) == 0 or len(t) < 2:
        return None
    k = int(np.floor((when - t[0]) / (t[1] - t[0]) + 1e-9))
    return float(u[k]) if 0 <= k < len(u) else None


def v_theta_difference_at(
    esmc: dict[str, np.ndarray], smc: dict[str, np.ndarray], when: float
) -> float | None:
    """abs(v_E(when) - v_S(when)) of the held voltages; None outside the common span.

    Table 5 (Case 6) reports "v_theta difference at 0.01 sec" instead of the initial one.
    The voltage applied at ``when`` is the one held since the last sample (not an
    interpolation between samples: for a sampling time that does not divide ``when`` the
    two differ, and a sample-rate oscillation would average out).

    Parameters
    ----------
    esmc, smc : dict of str to numpy.ndarray
        The two runs (``"t"``, ``"v_theta"``).
    when : float
        The time [s].

    Returns
    -------
    float or None
        The difference [V] (None outside the common span or on overflow).
    """
    n = _common(esmc, smc)
    t = np.asarray(esmc["t"], dtype=float)[:n]
    ve = held_value_at(t, np.asarray(esmc["v_theta"], dtype=float)[:n], when)
    vs = held_value_at(t, np.asarray(smc["v_theta"], dtype=float)[:n], when)
    if ve is None or vs is None:
        return None
    d = abs(ve - vs)  # Python floats: an overflow is inf, refused below
    return d if math.isfinite(d) else None
