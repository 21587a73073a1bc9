"""The sliding-mode control law (Eqs 59-70) derived from the derived dynamics.

The controller is solved from its reaching law, not transcribed: with the errors of
Eqs 59-60, the surfaces S = e_dot + a e (Eqs 61-62, dots restored) and the reaching law
S_dot = -K tanh(S) (Eqs 63-64), Eqs 65-68 are linear in v_theta / v_delta once the
derived theta_p_ddot (Eq 52) and delta_ddot (Eq 58) are substituted with the
disturbances set to zero, as the paper assumes (D_theta = 0, D_delta = 0).
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.newton import Derivation, derive, solve_for

NO_DISTURBANCE = {S.f_dp: 0, S.f_dl: 0, S.f_dr: 0}

# Eqs 59-60: tracking errors and their rates.
theta_e = S.theta_p - S.theta_d
theta_e_dot = S.theta_p_dot - S.theta_d_dot
delta_e = S.delta - S.delta_d
delta_e_dot = S.delta_dot - S.delta_d_dot
# Eqs 61-62: sliding surfaces.
S_theta = theta_e_dot + S.a_theta * theta_e
S_delta = delta_e_dot + S.a_delta * delta_e


def sliding_rate(acc: sp.Expr, ref_ddot: sp.Symbol, a: sp.Symbol, e_dot: sp.Expr) -> sp.Expr:
    """S_dot = e_ddot + a e_dot (Eqs 65-68) for a given acceleration."""
    return acc - ref_ddot + a * e_dot


@cache
def derive_smc() -> Derivation:
    """v_theta (Eq 69), v_delta (Eq 70), their D/E terms and the wheel voltages (50-51)."""
    dyn = derive()
    d = Derivation()
    th_dd = dyn["theta_p_ddot"].subs(NO_DISTURBANCE)
    de_dd = dyn["delta_ddot"].subs(NO_DISTURBANCE)

    # theta_p_ddot = D1 - E1 v_theta and delta_ddot = D3 + E3 v_delta (Eqs 69-70).
    d.add("E1", "69", sp.factor_terms(-sp.diff(th_dd, S.v_theta)))
    d.add("D1", "69", th_dd.subs(S.v_theta, 0))
    d.add("E3", "70", sp.factor_terms(sp.diff(de_dd, S.v_delta)))
    d.add("D3", "70", sp.expand(de_dd.subs(S.v_delta, 0)))

    # Eqs 63-68 solved for the voltages.
    reach_th = sp.Eq(sliding_rate(th_dd, S.theta_d_ddot, S.a_theta, theta_e_dot),
                     -S.K_theta * sp.tanh(S_theta))
    reach_de = sp.Eq(sliding_rate(de_dd, S.delta_d_ddot, S.a_delta, delta_e_dot),
                     -S.K_delta * sp.tanh(S_delta))
    v_th = solve_for(reach_th, S.v_theta)
    v_de = solve_for(reach_de, S.v_delta)
    d.add("v_theta", "69", v_th, S.v_theta)
    d.add("v_delta", "70", v_de, S.v_delta)
    return d
