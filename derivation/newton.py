"""The paper's Newtonian free-body equations (Eqs 3-31, 46-51) and their elimination.

Each equation is written as the paper states it, as a SymPy ``Eq`` labelled with its
number, and the elimination to the accelerations (Eqs 52, 53, 58) is done here by
SymPy, one paper step at a time, so that every printed intermediate (Eqs 32-42, 48,
49, 54-57) has a derived counterpart. Nothing here is copied from the printed closed
forms: the coefficient terms A, B1, C1, ... are read off the derived result by the
structure of Eqs 52, 53 and 58 (see :func:`derive`).

Dots lost in the paper's text extraction are restored from context (Eq 3 is
J*theta_p_ddot, Eq 31 has theta_W_ddot on the right, Eq 44 is the torque balance).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import sympy as sp

from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.symbols import (
    M_R,
    M_V,
    M_W,
    D,
    J_v,
    K_e,
    K_f,
    K_m,
    L_r,
    R,
    alpha_slope,
    c_R,
    f_dl,
    f_dp,
    f_dr,
    g,
    h,
    r,
    t,
)

# ---------------------------------------------------------------------------
# Derived quantities (auxiliary symbols, with their definitions).
# ---------------------------------------------------------------------------
M, L, J, J_r, J_w, J_delta = sp.symbols("M L J J_r J_w J_delta", positive=True)
M1_s, M2_s, M3_s = sp.symbols("M1 M2 M3", positive=True)

#: Definitions of the derived quantities, in dependency order.
AUX: dict[sp.Symbol, sp.Expr] = {
    J_delta: M * D**2 / 12,  # Eq 5: chassis as a rod of length D about its centre
    J_w: M_W * R**2 / 2,  # Eq 23: wheel as a uniform disc
    J: J_r + J_v,  # Eq 24: I = J_r + J_v (the J of Eq 3)
    J_r: M_R * L_r**2 / 3,  # Eq 26: rider as a rod about its end
    L: (M_V * h / 2 + M_R * c_R * L_r) / M,  # Eq 27: COG of two point masses
    M: M_R + M_V,  # below Eq 27
}


def expand_aux(expr: sp.Expr) -> sp.Expr:
    """Replace every derived quantity by its definition in table constants."""
    for sym, definition in AUX.items():
        expr = expr.subs(sym, definition)
    return expr


# Reaction forces and torques: the unknowns the elimination removes.
H_L, H_R, V_L, V_R, H_TL, H_TR = sp.symbols("H_L H_R V_L V_R H_TL H_TR", real=True)
C_L, C_R, C_theta, C_delta = sp.symbols("C_L C_R C_theta C_delta", real=True)
i_a, i_dot, v_e = sp.symbols("i i_dot v_e", real=True)
x_dd, y_dd = sp.symbols("x_ddot y_ddot", real=True)  # chassis COG accelerations
x_WL_dd, x_WR_dd = sp.symbols("x_WL_ddot x_WR_ddot", real=True)
x_WL_d, x_WR_d = sp.symbols("x_WL_dot x_WR_dot", real=True)

theta, x_wm, delta = S.theta_p_f, S.x_wm_f, S.delta_f
x_WL_f = sp.Function("x_WL")(t)
x_WR_f = sp.Function("x_WR")(t)

_TO_STATE = [
    (theta.diff(t, 2), S.theta_p_ddot),
    (x_wm.diff(t, 2), S.x_wm_ddot),
    (delta.diff(t, 2), S.delta_ddot),
    (theta.diff(t), S.theta_p_dot),
    (x_wm.diff(t), S.x_wm_dot),
    (delta.diff(t), S.delta_dot),
    (theta, S.theta_p),
    (x_wm, S.x_wm),
    (delta, S.delta),
]


def to_state(expr: sp.Expr) -> sp.Expr:
    """Replace time functions and their derivatives by the state symbols."""
    return expr.subs(_TO_STATE)


def solve_for(eq: sp.Eq, unknown: sp.Symbol) -> sp.Expr:
    """The solution of an equation that is linear in ``unknown`` (checked, not assumed).

    Written out rather than left to ``sp.solve``, which simplifies large expressions at
    length: for lhs - rhs = a*unknown + b, the solution is -b/a.
    """
    expr = eq.lhs - eq.rhs
    a = sp.diff(expr, unknown)
    if a.has(unknown) or a == 0:
        raise ValueError(f"equation is not linear in {unknown}: {eq}")
    return -expr.subs(unknown, 0) / a


@dataclass
class Item:
    """One derived result: an expression (or the RHS of an equation solved for a symbol)."""

    name: str
    equation: str
    expr: sp.Expr
    solved_for: sp.Symbol | None = None


@dataclass
class Derivation:
    items: dict[str, Item] = field(default_factory=dict)

    def add(self, name: str, equation: str, expr: sp.Expr, solved_for=None) -> sp.Expr:
        self.items[name] = Item(name, equation, expr, solved_for)
        return expr

    def __getitem__(self, name: str) -> sp.Expr:
        return self.items[name].expr


# ---------------------------------------------------------------------------
# The free-body equations as the paper states them.
# ---------------------------------------------------------------------------
s_th, c_th = sp.sin(S.theta_p), sp.cos(S.theta_p)

# Eq 3: J theta_p_ddot = (V_L + V_R) L sin(theta_p) - (H_L + H_R) L cos(theta_p) - (C_L + C_R)
EQ3 = sp.Eq(J * S.theta_p_ddot, (V_L + V_R) * L * s_th - (H_L + H_R) * L * c_th - (C_L + C_R))
# Eq 4: J_delta delta_ddot = H_L D/2 - H_R D/2
EQ4 = sp.Eq(J_delta * S.delta_ddot, H_L * D / 2 - H_R * D / 2)
# Gravity in the ground's frame (x along the slope, y normal to it): components along x and
# y per unit mass; on the paper's flat floor (alpha_slope = 0) they are 0 and -g.
G_X, G_Y = -g * sp.sin(alpha_slope), -g * sp.cos(alpha_slope)
# Eq 6: M x_ddot = f_dp + H_L + H_R (+ M G_X, gravity along a slope)
EQ6 = sp.Eq(M * x_dd, f_dp + H_L + H_R + M * G_X)
# Eq 8: F_Ctheta = (C_L + C_R)/L sin(theta_p)
F_Ctheta = (C_L + C_R) / L * s_th
# Eq 9 (Eq 7 with Eq 8): M y_ddot = V_L + V_R - M g + F_Ctheta (-M g -> M G_Y on a slope)
EQ9 = sp.Eq(M * y_dd, V_L + V_R + M * G_Y + F_Ctheta)
# Eq 10 with Eq 20: x = L sin(theta_p) + (x_WL + x_WR)/2 = L sin(theta_p) + x_wm
X_CHASSIS = L * sp.sin(theta) + x_wm
# Eq 13: y = -L - (-L cos(theta_p)) = -L (1 - cos(theta_p))
Y_CHASSIS = -L * (1 - sp.cos(theta))
# Eqs 11-12 with Eqs 14-15 (theta_W = x_W / R):  J_w x_W_ddot / R = C - H_T R
EQ11 = sp.Eq(J_w * x_WL_dd / R, C_L - H_TL * R)
EQ12 = sp.Eq(J_w * x_WR_dd / R, C_R - H_TR * R)
# Eqs 16-17: M_W x_W_ddot = f_d + H_T - H (+ M_W G_X, gravity along a slope)
EQ16 = sp.Eq(M_W * x_WL_dd, f_dl + H_TL - H_L + M_W * G_X)
EQ17 = sp.Eq(M_W * x_WR_dd, f_dr + H_TR - H_R + M_W * G_X)
# Eqs 20-22: x_wm = (x_WL + x_WR)/2, tan(delta) = (x_WL - x_WR)/D
WHEEL_L = x_wm + D * sp.tan(delta) / 2
WHEEL_R = x_wm - D * sp.tan(delta) / 2


def eq30(v: sp.Expr, theta_W_dot: sp.Expr, current: sp.Expr = i_a,
         current_dot: sp.Expr = i_dot) -> sp.Eq:
    """Eq 30 (Kirchhoff's voltage law on one armature) with Eq 29's back-EMF
    v_e = K_e theta_W_dot: v - r i - L_i di/dt - v_e = 0."""
    return sp.Eq(v - r * current - S.L_i * current_dot - K_e * theta_W_dot, 0)


def _motor_torque(v: sp.Expr, x_W_dot: sp.Expr, current: sp.Expr | None = None) -> sp.Expr:
    """Eqs 28-31 and 43-47 for one wheel: torque C from voltage v and wheel speed.

    Eq 29 v_e = K_e theta_W_dot, Eq 30 with L_i = 0: v - r i - v_e = 0 (Eq 43, the
    current algebraic), Eq 28 C_m = K_m i, Eq 31 with t_a = 0 and the rotor inertia lumped
    into the wheel: C = C_m - K_f theta_W_dot. The paper takes K_f = 0 (kept here as a
    parameter, nominal 0). ``current`` given (a state of paper_inductance, which keeps
    L_i), v is not used: Eq 30 is then that current's own equation.
    """
    theta_W_dot = x_W_dot / R  # Eqs 14-15 differentiated
    if current is None:  # Eqs 29-30 with L_i = 0 -> 43
        current = solve_for(eq30(v, theta_W_dot).subs(S.L_i, 0), i_a)
    return K_m * current - K_f * theta_W_dot  # Eqs 28, 31 -> 46, 47


@cache
def derive() -> Derivation:
    """Run the paper's elimination step by step; return every intermediate and result."""
    d = Derivation()
    tsub = to_state

    # Eq 32: Eqs 6 and 9 into Eq 3 (eliminate the chassis reaction sums).
    h_r = solve_for(EQ6, H_R)
    v_r_ = solve_for(EQ9, V_R)
    eq32 = sp.Eq(EQ3.lhs, sp.expand(EQ3.rhs.subs({H_R: h_r, V_R: v_r_})))
    d.add("eq32", "32", solve_for(eq32, S.theta_p_ddot), S.theta_p_ddot)

    # Eqs 33-35: chassis COG kinematics differentiated twice.
    x_ddot = tsub(X_CHASSIS.diff(t, 2))  # Eq 41
    y_ddot = tsub(Y_CHASSIS.diff(t, 2))
    d.add("eq33", "33", sp.expand(x_ddot * c_th))
    d.add("eq34", "34", sp.expand(y_ddot * s_th))
    eq35 = sp.expand(y_ddot * s_th - x_ddot * c_th)
    d.add("eq35", "35", sp.expand(eq35.subs(c_th**2, 1 - s_th**2)))
    d.add("eq41", "41", x_ddot)

    # Eq 36: Eq 35 into Eq 32 (J = J_r + J_v, Eq 24).
    eq36 = eq32.subs({x_dd: x_ddot, y_dd: y_ddot})
    theta_dd_36 = solve_for(eq36, S.theta_p_ddot)
    d.add("eq36", "36", theta_dd_36, S.theta_p_ddot)

    # Eqs 37-40: wheel balances.
    eq37 = sp.Eq(EQ16.lhs + EQ17.lhs, EQ16.rhs + EQ17.rhs)
    h_tl, h_tr = solve_for(EQ11, H_TL), solve_for(EQ12, H_TR)
    d.add("eq38", "38", h_tl, H_TL)
    # Eq 40: Eqs 6, 20, 23, 38, 39 into Eq 37 (x_WL_ddot + x_WR_ddot = 2 x_wm_ddot).
    wheel_sum = {x_WL_dd: 2 * S.x_wm_ddot - x_WR_dd}
    eq40 = eq37.subs({H_TL: h_tl, H_TR: h_tr, H_R: h_r}).subs(wheel_sum)
    eq40 = sp.Eq(sp.expand(eq40.lhs), sp.expand(eq40.rhs))
    d.add("eq40", "40", solve_for(eq40, S.x_wm_ddot), S.x_wm_ddot)
    # Eq 42: Eq 41 into Eq 40.
    eq42 = eq40.subs(x_dd, x_ddot)
    x_dd_42 = solve_for(eq42, S.x_wm_ddot)
    d.add("eq42", "42", x_dd_42, S.x_wm_ddot)

    # Eqs 43-51: motor model and decoupled voltages.
    x_WL_dot = tsub(WHEEL_L.diff(t))
    x_WR_dot = tsub(WHEEL_R.diff(t))
    v_l_, v_r_ = S.v_l, S.v_r
    c_l = _motor_torque(v_l_, x_WL_d)
    c_r = _motor_torque(v_r_, x_WR_d)
    d.add("eq46", "46", c_l, C_L)
    # Eqs 50-51 inverted: v_theta = v_l + v_r, v_delta = v_l - v_r.
    volts = sp.solve([sp.Eq(S.v_theta, v_l_ + v_r_), sp.Eq(S.v_delta, v_l_ - v_r_)], [v_l_, v_r_])
    d.add("v_l", "50", volts[v_l_], S.v_l)
    d.add("v_r", "51", volts[v_r_], S.v_r)
    speeds = {x_WL_d: x_WL_dot, x_WR_d: x_WR_dot}
    c_th_v = sp.expand((c_l + c_r).subs(speeds).subs(volts))  # Eq 48
    c_de_v = sp.expand((c_l - c_r).subs(speeds).subs(volts))  # Eq 49
    d.add("eq48", "48", c_th_v, C_theta)
    d.add("eq49", "49", c_de_v, C_delta)
    m1 = d.add("M1", "52", sp.diff(c_th_v, S.v_theta))
    m2 = d.add("M2", "52", -sp.diff(c_th_v, S.x_wm_dot))
    m3 = d.add("M3", "58", -sp.diff(c_de_v, S.delta_dot))

    # Eqs 52-53: solve Eqs 36 and 42 simultaneously; torques through C_theta.
    torques = {C_L: (C_theta + C_delta) / 2, C_R: (C_theta - C_delta) / 2}
    # Eq 36 is the torque balance of Eq 3, Eq 42 the force balance of Eq 37: their
    # left-minus-right sides are the two rows of the mass matrix, unscaled.
    balances = [(e.lhs - e.rhs).subs(torques) for e in (eq36, eq42)]
    mass, rhs = sp.linear_eq_to_matrix(balances, [S.theta_p_ddot, S.x_wm_ddot])
    mass = mass.applyfunc(sp.expand)
    a_det = d.add("A", "52", sp.expand(mass.det().subs(c_th**2, 1 - s_th**2)))
    adj = mass.adjugate()
    n_theta = sp.expand((adj * rhs)[0])
    n_x = sp.expand((adj * rhs)[1])
    dist0 = {f_dp: 0, f_dl: 0, f_dr: 0}
    b1 = d.add("B1", "52", sp.factor_terms(-sp.diff(n_theta, C_theta)))
    c1 = d.add("C1", "52", sp.factor_terms(n_theta.subs(C_theta, 0).subs(dist0)))
    d_theta = d.add("D_theta", "52", sp.factor_terms(-(n_theta - n_theta.subs(dist0))))
    b2 = d.add("B2", "53", sp.factor_terms(sp.diff(n_x, C_theta)))
    c2 = d.add("C2", "53", sp.factor_terms(n_x.subs(C_theta, 0).subs(dist0)))
    d_x = d.add("D_x", "53", sp.factor_terms(n_x - n_x.subs(dist0)))
    # Eq 48 as M1 v_theta - M2 x_wm_dot, plus whatever else the torques carry (nothing in
    # the paper; a load torque or another constant a user adds to the motor model), so an
    # edit of Eqs 28-31 cannot vanish between the free-body equations and Eqs 52-53.
    rest = sp.expand(c_th_v - m1 * S.v_theta + m2 * S.x_wm_dot)
    c_theta_u = m1 * S.v_theta - m2 * S.x_wm_dot + rest
    # Eqs 52-53 with the pitch torque C_theta left standing (for the inductance variant).
    th_dd = d.add("theta_p_ddot_torque", "52", (c1 - b1 * C_theta - d_theta) / a_det)
    x_dd_ = d.add("x_wm_ddot_torque", "53", (c2 + b2 * C_theta + d_x) / a_det)
    d.add("theta_p_ddot", "52", th_dd.subs(C_theta, c_theta_u))
    d.add("x_wm_ddot", "53", x_dd_.subs(C_theta, c_theta_u))

    # Eqs 54-58: yaw.
    h_l = solve_for(EQ16.subs(H_TL, h_tl), H_L)  # Eq 54
    h_r_w = solve_for(EQ17.subs(H_TR, h_tr), H_R)  # Eq 55
    d.add("eq54", "54", h_l, H_L)
    hl_minus_hr = sp.expand((h_l - h_r_w).subs({C_L: (C_theta + C_delta) / 2,
                                                C_R: (C_theta - C_delta) / 2}))
    d.add("eq56", "56", hl_minus_hr)
    wheel_diff = sp.expand(tsub((WHEEL_L - WHEEL_R).diff(t, 2)))  # Eq 57
    d.add("eq57", "57", wheel_diff)
    # x_WL_ddot - x_WR_ddot enters Eq 56 only as a difference: substitute x_WL_ddot.
    hl_minus_hr = hl_minus_hr.subs(x_WL_dd, x_WR_dd + wheel_diff)
    eq58_torque = sp.Eq(EQ4.lhs, hl_minus_hr * D / 2)
    # Eq 58 with the yaw torque C_delta left standing (the inductance variant's currents
    # give their own C_delta); expanded, x_WR_ddot cancels.
    d.add("delta_ddot_torque", "58", sp.expand(solve_for(eq58_torque, S.delta_ddot)),
          S.delta_ddot)
    delta_dd = solve_for(eq58_torque.subs(C_delta, c_de_v), S.delta_ddot)
    # Eq 58's normalisation: v_delta enters as 12 M1 v_delta / A3.
    a3 = d.add("A3", "58", sp.factor_terms(sp.cancel(12 * m1 / sp.diff(delta_dd, S.v_delta))))
    n_delta = sp.expand(delta_dd * a3)
    d_delta = d.add("D_delta", "58", sp.factor_terms(n_delta - n_delta.subs(dist0)))
    free = n_delta.subs(dist0).subs(S.v_delta, 0)
    b3 = d.add("B3", "58", sp.factor_terms(sp.expand(-(free + 12 * m3 * S.delta_dot))))
    d.add("delta_ddot", "58", (12 * m1 * S.v_delta - 12 * m3 * S.delta_dot - b3 + d_delta) / a3)
    return d


def accelerations() -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(theta_p_ddot, x_wm_ddot, delta_ddot) of Eqs 52, 53, 58 in table constants."""
    d = derive()
    return tuple(expand_aux(d[k]) for k in ("theta_p_ddot", "x_wm_ddot", "delta_ddot"))


def state_derivative() -> list[sp.Expr]:
    """x_dot for x = STATE: the kinematic rows and Eqs 52, 53, 58."""
    th_dd, x_dd_, de_dd = accelerations()
    return [S.theta_p_dot, th_dd, S.x_wm_dot, x_dd_, S.delta_dot, de_dd]
