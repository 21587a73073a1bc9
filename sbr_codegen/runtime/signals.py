"""Input signals of a run, shared by the compiled path and the NumPy baseline.

The yaw reference (theta_Pd = 0; delta_d a sinusoid with its exact derivatives), the
optional disturbance pulse and the optional seeded measurement noise.
"""

from __future__ import annotations

import numpy as np

from sbr_codegen.runtime.scenario import Scenario


def reference_signal(sc: Scenario, n: int) -> np.ndarray:
    """(n, 6) = theta_d (the constant theta_pd), its rates (0), delta_d = A sin(w t) and its
    exact derivatives."""
    t = np.arange(n) * sc.simulation.Ts
    a, w = sc.reference.delta_amplitude, 2 * np.pi * sc.reference.delta_frequency
    ref = np.zeros((n, 6))
    ref[:, 0] = sc.reference.theta_pd
    ref[:, 3], ref[:, 4], ref[:, 5] = a * np.sin(w * t), a * w * np.cos(w * t), \
        -a * w**2 * np.sin(w * t)
    return ref


def disturbance_signal(sc: Scenario, n: int) -> np.ndarray | None:
    """(n, 3) disturbance forces (f_dp, f_dl, f_dr): one pulse, or None when off."""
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
    """(n+1, 6) seeded Gaussian measurement noise, or None when off."""
    std = np.asarray(sc.realism.noise_std, float)
    if not std.any():
        return None
    with np.errstate(over="ignore"):  # an absurd std gives an infinite measurement: a fall
        return np.random.default_rng(sc.realism.seed).normal(0.0, 1.0, (n + 1, 6)) * std


__all__ = ["disturbance_signal", "noise_signal", "reference_signal"]
