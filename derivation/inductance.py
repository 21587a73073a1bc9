"""The paper's model without Eq 43's assumption L_i = 0: the armature currents i_L, i_R as two
more states (the model variant ``paper_inductance``).

Eq 30 keeps its inductance, v - r i - L_i di/dt - v_e = 0 with the back-EMF v_e =
K_e theta_W_dot (Eq 29), so each motor's current obeys

    di/dt = (v - r i - K_e theta_W_dot) / L_i,

with v_l, v_r from v_theta, v_delta (Eqs 50-51) and theta_W_dot = x_W_dot / R (Eqs 14-15,
20-22 differentiated), instead of being Eq 43's algebraic function of voltage and speed.
The torques are Eqs 28 and 31 on these currents (C = K_m i - K_f theta_W_dot) and the
mechanics is the paper's own: Eqs 52-53 with C_theta = C_L + C_R and Eq 58 with
C_delta = C_L - C_R, as :func:`sbr_codegen.derivation.newton.derive` leaves them with the
torques standing. Nothing else changes, so with the currents of Eq 43
(:func:`quasi_static_currents`) the six mechanical rows are the paper's x_dot exactly
(tests/test_inductance.py), and as L_i -> 0 the currents relax onto Eq 43 within
tau = L_i / r: the variant converges to the paper's model, its error scaling like L_i.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from sbr_codegen.derivation import newton as Nw
from sbr_codegen.derivation import symbols as S


def _wheel_speeds() -> tuple[sp.Expr, sp.Expr]:
    """x_WL_dot, x_WR_dot in the state (Eqs 20-22 differentiated)."""
    return tuple(Nw.to_state(w.diff(S.t)) for w in (Nw.WHEEL_L, Nw.WHEEL_R))


@cache
def quasi_static_currents() -> tuple[sp.Expr, sp.Expr]:
    """(i_L, i_R) of Eq 43 (Eq 30 with L_i = 0) at the state and the voltages: the currents
    the paper's model has, and those the variant relaxes to as L_i -> 0."""
    d = Nw.derive()
    volts = (d["v_l"], d["v_r"])  # Eqs 50-51 inverted
    return tuple(Nw.solve_for(Nw.eq30(v, w / S.R).subs(S.L_i, 0), Nw.i_a)
                 for v, w in zip(volts, _wheel_speeds(), strict=True))


@cache
def state_derivative() -> list[sp.Expr]:
    """x_dot for x = STATE + CURRENTS: the kinematic rows, Eqs 52, 53 and 58 with the
    currents' torques, and Eq 30 solved for each di/dt.

    Returns
    -------
    list of sympy.Expr
        One row per state, in STATE_DOT + CURRENTS_DOT order, in table constants.
    """
    d = Nw.derive()
    w_l, w_r = _wheel_speeds()
    # Eqs 28, 31 on the state currents (v is not used when the current is given).
    c_l = Nw._motor_torque(d["v_l"], w_l, S.i_L)
    c_r = Nw._motor_torque(d["v_r"], w_r, S.i_R)
    torques = {Nw.C_theta: c_l + c_r, Nw.C_delta: c_l - c_r}
    th_dd, x_dd, de_dd = (Nw.expand_aux(d[k].subs(torques)) for k in (
        "theta_p_ddot_torque", "x_wm_ddot_torque", "delta_ddot_torque"))
    if any(e.has(Nw.C_theta, Nw.C_delta) for e in (th_dd, x_dd, de_dd)):
        raise AssertionError("a torque symbol survived the substitution of the currents")
    currents = [Nw.solve_for(Nw.eq30(v, w / S.R, i, i_dot), i_dot) for v, w, i, i_dot in zip(
        (d["v_l"], d["v_r"]), (w_l, w_r), S.CURRENTS, S.CURRENTS_DOT, strict=True)]
    return [S.theta_p_dot, th_dd, S.x_wm_dot, x_dd, S.delta_dot, de_dd, *currents]
