"""The settings the paper leaves open, as coordinates a fit can move.

Each :class:`OpenSetting` names a setting of ``defaults.toml`` and the box a fit may search
(log10 scale for variances and times). A point is a dict ``{name: value}``; it maps to the
overlay of defaults.toml that sets it (:func:`overlay`, written as calibrated.toml) and onto
any scenario (:func:`with_settings`). Coordinates z in [0, 1] span each box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime.manifest import NX, NXA
from sbr_codegen.runtime.scenario import Scenario

#: Where the estimated M_R, L_r sit on the diagonals of the EKF's P0 and Q (after x).
I_MR, I_LR = range(NX, NXA)


@dataclass(frozen=True)
class OpenSetting:
    """A setting the paper leaves open, with the box the fit may search."""

    name: str
    group: str
    lo: float
    hi: float
    log: bool
    unit: str
    doc: str

    def to_z(self, v: float) -> float:
        if self.log:
            return (math.log10(v) - math.log10(self.lo)) / math.log10(self.hi / self.lo)
        return (v - self.lo) / (self.hi - self.lo)

    def from_z(self, z: float) -> float:
        z = min(max(float(z), 0.0), 1.0)
        if self.log:
            return 10 ** (math.log10(self.lo) + z * math.log10(self.hi / self.lo))
        return self.lo + z * (self.hi - self.lo)


_S = OpenSetting
OPEN_SETTINGS: tuple[OpenSetting, ...] = (
    _S("delta_amplitude", "yaw", 1e-3, 1.0, True, "rad", "amplitude of delta_d"),
    _S("delta_frequency", "yaw", 1e-2, 1.0, True, "Hz", "frequency of delta_d"),
    _S("Ts", "sampling", 5e-4, 1e-2, True, "s", "sampling time of SMC and EKF"),
    _S("P0_states", "ekf", 1e-12, 1e-2, True, "", "P0 of the six states"),
    _S("P0_M_R", "ekf", 1e-1, 1e5, True, "kg^2", "P0 of M_R"),
    _S("P0_L_r", "ekf", 1e-4, 1e2, True, "m^2", "P0 of L_r"),
    _S("Q_states", "ekf", 1e-20, 1e-6, True, "", "Q (per step) of the six states"),
    _S("Q_M_R", "ekf", 1e-8, 1e2, True, "kg^2", "Q (per step) of M_R"),
    _S("Q_L_r", "ekf", 1e-12, 1e0, True, "m^2", "Q (per step) of L_r"),
    _S("R_states", "ekf", 1e-16, 1e-2, True, "", "R of the six measured states"),
    _S("theta_p0", "initial", -1e-3, 1e-3, False, "rad", "initial theta_P"),
    _S("theta_p_dot0", "initial", -1e-2, 1e-2, False, "rad/s", "initial theta_P_dot"),
    _S("x_wm_dot0", "initial", -1.0, 1.0, False, "m/s", "initial x_wm_dot"),
    _S("settle_band", "band", 1e-7, 1e-3, True, "rad", "settling band of theta_P"),
)
SETTINGS = {s.name: s for s in OPEN_SETTINGS}
METRIC_SETTINGS = ("settle_band",)  # define metrics only: changing them needs no new run


def setting_values(sc: Scenario) -> dict[str, float]:
    """The open settings of a scenario (its defaults)."""
    P0, Q, R = (np.diag(m) for m in (sc.ekf.P0, sc.ekf.Q, sc.ekf.R))
    return {"delta_amplitude": sc.reference.delta_amplitude,
            "delta_frequency": sc.reference.delta_frequency, "Ts": sc.simulation.Ts,
            "P0_states": float(P0[0]), "P0_M_R": float(P0[I_MR]), "P0_L_r": float(P0[I_LR]),
            "Q_states": float(Q[0]), "Q_M_R": float(Q[I_MR]), "Q_L_r": float(Q[I_LR]),
            "R_states": float(R[0]), "theta_p0": sc.initial.theta_p,
            "theta_p_dot0": sc.initial.theta_p_dot, "x_wm_dot0": sc.initial.x_wm_dot,
            "settle_band": sc.simulation.settle_band}


def overlay(values: dict[str, float]) -> dict[str, dict]:
    """The defaults overlay (TOML tables of defaults.toml) that sets these values."""
    v = values
    return {
        "simulation": {"Ts": v["Ts"], "settle_band": v["settle_band"]},
        "initial": {"theta_p": v["theta_p0"], "theta_p_dot": v["theta_p_dot0"],
                    "x_wm_dot": v["x_wm_dot0"]},
        "reference": {"delta_amplitude": v["delta_amplitude"],
                      "delta_frequency": v["delta_frequency"]},
        "ekf": {"P0_diag": [v["P0_states"]] * 6 + [v["P0_M_R"], v["P0_L_r"]],
                "Q_diag": [v["Q_states"]] * 6 + [v["Q_M_R"], v["Q_L_r"]],
                "R_diag": [v["R_states"]] * 6},
    }


def with_settings(sc: Scenario, values: dict[str, float]) -> Scenario:
    """``sc`` with the open settings replaced (validated; every other setting kept)."""
    o = overlay(values)
    ekf = {k.removesuffix("_diag"): np.diag(d) for k, d in o["ekf"].items()}
    return sc.with_changes(**o["simulation"], **o["initial"], **o["reference"], **ekf)
