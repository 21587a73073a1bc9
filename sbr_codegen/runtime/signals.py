"""Input signals of a run, shared by the compiled path and the NumPy baseline.

The yaw reference (theta_Pd = 0; delta_d a sinusoid with its exact derivatives), the
optional disturbance pulse and the optional seeded measurement noise.
"""

from __future__ import annotations

import numpy as np

from sbr_codegen.runtime.manifest import NREF, NX, REFERENCE_NAMES
from sbr_codegen.runtime.scenario import Scenario


def reference_signal(sc: Scenario, n: int) -> np.ndarray:
    """The reference of every period: theta_d = theta_pd (a constant: 0 in the paper, the
    equilibrium pitch on a slope) and delta_d = A sin(w t) (Eqs 59-60).

    Parameters
    ----------
    sc : Scenario
        Its ``[reference]`` gives theta_pd, A and w / (2 pi), ``[simulation]`` Ts.
    n : int
        Periods.

    Returns
    -------
    numpy.ndarray, shape (n, 6)
        theta_d, its two rates (0), delta_d and its exact first and second derivatives.
    """
    a, w = sc.reference.delta_amplitude, 2 * np.pi * sc.reference.delta_frequency
    wt = np.arange(n) * sc.simulation.Ts
    wt *= w  # w t; in place, as the rest: a 60 s run's columns are 480 KB each, and every
    # new array of that size is fresh pages to fault in (about 1 ms of a 20 s run's 22)
    ref = np.zeros((n, NREF))
    col = {name: k for k, name in enumerate(REFERENCE_NAMES)}
    ref[:, col["theta_d"]] = sc.reference.theta_pd
    sin_wt = np.sin(wt)
    np.multiply(a, sin_wt, out=ref[:, col["delta_d"]])
    np.multiply(-a * w**2, sin_wt, out=ref[:, col["delta_d_ddot"]])
    np.multiply(a * w, np.cos(wt, out=wt), out=ref[:, col["delta_d_dot"]])
    return ref


def disturbance_signal(sc: Scenario, n: int) -> np.ndarray | None:
    """The disturbance forces of every period: one pulse, or nothing.

    Parameters
    ----------
    sc : Scenario
        Its ``[realism]`` gives the pulse's forces, start and duration.
    n : int
        Periods.

    Returns
    -------
    numpy.ndarray, shape (n, 3), or None
        (f_dp, f_dl, f_dr) [N] per period; None when every force or the duration is 0.
    """
    r = sc.realism
    forces = [r.disturbance_f_dp, r.disturbance_f_dl, r.disturbance_f_dr]
    start, dur = r.disturbance_start, r.disturbance_duration
    if not any(forces) or dur == 0:
        return None
    t = np.arange(n) * sc.simulation.Ts
    d = np.zeros((n, 3))
    d[(t >= start) & (t < start + dur)] = forces
    return d


def noise_signal(sc: Scenario, n: int) -> np.ndarray | None:
    """Seeded Gaussian measurement noise of every sample, or nothing.

    Parameters
    ----------
    sc : Scenario
        Its ``[realism]`` gives the standard deviation per state and the seed.
    n : int
        Periods (the noise has one row more: every sample).

    Returns
    -------
    numpy.ndarray, shape (n + 1, 6), or None
        The noise added to each measured state; None when every deviation is 0.
    """
    std = np.asarray(sc.realism.noise_std, float)
    if not std.any():
        return None
    with np.errstate(over="ignore"):  # an absurd std gives an infinite measurement: a fall
        return np.random.default_rng(sc.realism.seed).normal(0.0, 1.0, (n + 1, NX)) * std


__all__ = ["disturbance_signal", "noise_signal", "reference_signal"]
