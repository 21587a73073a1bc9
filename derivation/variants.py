"""Variants of the paper's model with one cause of a difference removed, and the energy the
paper's own equations conserve: the symbolic side of ``sbr-codegen audit``.

- :func:`pitch_travel` solves the paper's Eqs 36 and 42 together (as Eqs 52-53),
  optionally without the (1 + sin^2 theta_p) that F_Ctheta (Eq 8) puts on C_theta in the
  pitch row, and with Eq 29's back-EMF from the wheel speed relative to the chassis.
- :func:`paper_energy` is the mechanical energy consistent with Eqs 36, 42 and 58.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from sbr_codegen.derivation import newton as Nw
from sbr_codegen.derivation import symbols as S


@cache
def pitch_travel(sin2_factor: bool = True, back_emf: str = "absolute") -> tuple[sp.Expr, sp.Expr]:
    """(theta_p_ddot, x_wm_ddot) of the paper's Eqs 36 and 42 solved together, in the table
    constants; ``back_emf="relative"`` uses x_wm_dot - R theta_p_dot in Eq 48."""
    d = Nw.derive()
    pitch = d["eq36"]
    if not sin2_factor:
        k = 1 + sp.sin(S.theta_p) ** 2
        pitch = pitch.subs({Nw.C_L: Nw.C_L / k, Nw.C_R: Nw.C_R / k})
    c_theta = d["eq48"]
    if back_emf == "relative":
        c_theta = c_theta.subs(S.x_wm_dot, S.x_wm_dot - S.R * S.theta_p_dot)
    torques = {Nw.C_L: (Nw.C_theta + Nw.C_delta) / 2, Nw.C_R: (Nw.C_theta - Nw.C_delta) / 2}
    rows = [sp.expand((acc - e).subs(torques).subs(Nw.C_theta, c_theta))
            for acc, e in ((S.theta_p_ddot, pitch), (S.x_wm_ddot, d["eq42"]))]
    mass, rhs = sp.linear_eq_to_matrix(rows, S.STATE_DOT[1:4:2])
    (m11, m12), (m21, m22) = mass.tolist()
    det = m11 * m22 - m12 * m21
    sol = (Nw.expand_aux((m22 * rhs[0] - m12 * rhs[1]) / det),
           Nw.expand_aux((m11 * rhs[1] - m21 * rhs[0]) / det))
    if any(e.has(Nw.C_delta) for e in sol):
        raise AssertionError("C_delta should cancel from the pitch and travel rows")
    return sol


def paper_energy(naive_yaw: bool = False) -> sp.Expr:
    """Mechanical energy consistent with the paper's own equations (Eqs 36, 42, 58).

    Pitch/travel: T = 1/2 [(J + M L^2) th'^2 + 2 M L cos(th) th' x' + (M + 2 M_W + 2 J_w/R^2)
    x'^2], V = M g L cos(th): the mass matrix of Eqs 36 and 42 (its determinant is the A of
    Eq 52). Yaw: Eq 58 is I_58 delta'' + 2 k sec^2 tan delta'^2 = Q with I_58 = J_delta +
    k sec^2(delta), k = (M_W + J_w/R^2) D^2/2; it is not Lagrange's form for 1/2 I_58 delta'^2,
    but conserves 1/2 I_58^2 / I_58(0) delta'^2 (integrating factor I_58), used here
    (``naive_yaw``: 1/2 I_58 delta'^2 instead, for comparison).
    """
    th, w, v, de, de_d = S.theta_p, S.theta_p_dot, S.x_wm_dot, S.delta, S.delta_dot
    M, L, J = Nw.M, Nw.L, Nw.J
    m_x = M + 2 * (S.M_W + Nw.J_w / S.R**2)
    T = ((J + M * L**2) * w**2 + 2 * M * L * sp.cos(th) * w * v + m_x * v**2) / 2
    V = M * S.g * L * sp.cos(th)
    k = (S.M_W + Nw.J_w / S.R**2) * S.D**2 / 2
    i58 = Nw.J_delta + k / sp.cos(de) ** 2
    yaw = i58 if naive_yaw else i58**2 / i58.subs(de, 0)
    return Nw.expand_aux(T + V + yaw * de_d**2 / 2)
