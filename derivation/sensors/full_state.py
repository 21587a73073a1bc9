"""The paper's measurement: every state measured (y = x; "the pitch angle, pitch rate, yaw
angle, yaw rate, forward distance traveled, and forward velocity are measured using the
IMU package", Section 4), in the order of ``STATE``."""

from __future__ import annotations

from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.sensors import Channel, SensorSet

#: The unit of each state (Table 8: rad, rad/s, m, m/s).
UNITS = {"theta_p": "rad", "theta_p_dot": "rad/s", "x_wm": "m", "x_wm_dot": "m/s",
         "delta": "rad", "delta_dot": "rad/s"}


def sensors() -> SensorSet:
    return SensorSet(tuple(Channel(x.name, UNITS[x.name], x) for x in S.STATE))
