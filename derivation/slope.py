"""The robot at rest on a slope: the pitch at which it can stand still and the voltage that
holds it there, from a model's own equations (not in the paper, whose floor is flat).

At rest (theta_p_dot = x_wm_dot = 0, no yaw, no disturbance) each model's pitch and travel
rows are linear in v_theta: theta_p_ddot = (a_1 + b_1 v_theta)/den, x_wm_ddot = (a_2 + b_2
v_theta)/den. Both vanish when v_theta = -a_1 / b_1 and a_1 b_2 - a_2 b_1 = 0, a condition
on theta_p alone. Factored, it is (theta_p measured from the ground's normal,
M L = M_V h/2 + M_R c_R L_r the COG's moment, Eq 27):

- the paper's model (Eqs 52-53): M L sin(theta_p - alpha) = R (M + 2 M_W) sin(alpha)
  (1 + sin^2 theta_p), the (1 + sin^2) being Eq 8's factor on the motor torque;
- the Lagrangian models: M L sin(theta_p - alpha) = R (M + 2 M_W) sin(alpha), i.e.
  theta_p = alpha + asin(R (M + 2 M_W) sin(alpha) / (M L)): the chassis leans past the
  vertical so that gravity's torque about the axle balances the motor torque that holds
  the whole robot, R (M + 2 M_W) g sin(alpha).

:data:`CONDITION` states these forms; :func:`condition` derives them from the models and
tests/test_slope.py checks the two agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from sbr_codegen.derivation import symbols as S

#: The state at rest: no pitch rate, no travel speed, no yaw, no disturbance, no yaw voltage.
REST = {S.theta_p_dot: 0, S.x_wm_dot: 0, S.delta: 0, S.delta_dot: 0, S.v_delta: 0,
        S.f_dp: 0, S.f_dl: 0, S.f_dr: 0}
_ML = S.M_V * S.h / 2 + S.M_R * S.c_R * S.L_r  # M L of Eq 27
_HOLD = S.R * (S.M_R + S.M_V + 2 * S.M_W) * sp.sin(S.alpha_slope)
#: The equilibrium conditions, as stated above (zero at the equilibrium pitch).
CONDITION = {
    "paper": _ML * sp.sin(S.theta_p - S.alpha_slope) - _HOLD * (1 + sp.sin(S.theta_p) ** 2),
    "lagrangian": _ML * sp.sin(S.theta_p - S.alpha_slope) - _HOLD,
}


@dataclass(frozen=True)
class Equilibrium:
    """A model's rest on a slope: ``condition`` (zero at the equilibrium pitch, a factor of
    a_1 b_2 - a_2 b_1) and ``v_theta`` (the holding voltage as a function of the pitch)."""

    condition: sp.Expr
    v_theta: sp.Expr


def condition(x_dot: list[sp.Expr]) -> Equilibrium:
    """The rest equilibrium of a model given its x_dot (STATE order)."""
    rows = []
    for k in (1, 3):  # theta_p_ddot, x_wm_ddot
        num, _ = sp.fraction(sp.together(x_dot[k].subs(REST)))
        rows.append((num.subs(S.v_theta, 0), sp.diff(num, S.v_theta)))
    (a1, b1), (a2, b2) = rows
    if any(b.has(S.v_theta) for b in (b1, b2)):
        raise ValueError("the rows are not linear in v_theta at rest")
    v_theta = sp.cancel(-a1 / b1)
    factors = sp.factor_list(sp.expand(a1 * b2 - a2 * b1))[1]
    with_slope = [f for f, _ in factors if f.has(S.alpha_slope)]
    if len(with_slope) != 1:
        raise ValueError(f"expected one factor carrying the slope, found {len(with_slope)}")
    return Equilibrium(with_slope[0], v_theta)


def pitch(eq: Equilibrium, values: dict[sp.Symbol, float]) -> float:
    """The equilibrium pitch for numeric constants ``values`` (every symbol of the table),
    by Newton's method from the slope angle itself (the root nearest the upright)."""
    f = sp.lambdify(S.theta_p, eq.condition.subs(values), "math")
    df = sp.lambdify(S.theta_p, sp.diff(eq.condition, S.theta_p).subs(values), "math")
    x = float(values[S.alpha_slope])
    for _ in range(50):
        step = f(x) / df(x)
        x -= step
        if abs(step) < 1e-15:
            return x
    raise ValueError("Newton's method did not converge on the equilibrium pitch")
