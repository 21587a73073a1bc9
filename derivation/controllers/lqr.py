"""Linear-quadratic state feedback on the six states about the reference:
u = -K (x - x_ref), x_ref = (theta_d, theta_d_dot, 0, 0, delta_d, delta_d_dot).

The gains are the 12 entries of K (row-major: v_theta's row, then v_delta's), designed at
run time (``sbr_codegen.runtime.lqr``) from the generated linearisation at the upright and
the scenario's [lqr] weights; ELQR re-designs them from the EKF's estimate of the rider.
Diagnostics: the pitch and yaw tracking errors (Eqs 59-60)."""

from __future__ import annotations

import sympy as sp

from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.controllers import ControlLaw

#: K[i, j]: gain from state j to input i, named K_<input>__<state>.
K = sp.Matrix(len(S.INPUT), len(S.STATE), lambda i, j: sp.Symbol(
    f"K_{S.INPUT[i].name}__{S.STATE[j].name}", real=True))
#: The reference state: pitch and yaw references with their rates; the wheel travel at 0.
X_REF = (S.theta_d, S.theta_d_dot, 0, 0, S.delta_d, S.delta_d_dot)


def law() -> ControlLaw:
    e = sp.Matrix([x - r for x, r in zip(S.STATE, X_REF, strict=True)])
    u = -K * e
    return ControlLaw(v_theta=u[0], v_delta=u[1],
                      diagnostics=(("theta_e", e[0]), ("delta_e", e[4])),
                      gains=tuple(K), design="lqr")
