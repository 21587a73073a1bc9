"""What the paper prints, transcribed as printed, with equation numbers.

Source: ../shared/paper/000_2ed3fda5fc1a7a87.txt (PLOS ONE, doi 10.1371/journal.pone.0285495).
Transcription rules:
- Numbers of the paper become the symbols of the table: 1.49 -> J_v (Eq 25),
  4.47 -> 3*J_v, 0.55 -> c_R (Eq 27). Nothing else is changed.
- Dots lost in the text extraction are restored where the paper's own next equation
  fixes them (Eq 33's "L cos^2 theta_p" multiplies theta_p_ddot; Eq 34's two terms are
  theta_p_dot^2 and theta_p_ddot; Eq 61's first term is the error rate; in Eq 70 the
  hats are double/single dots of delta_d, delta_e). Misprints are *not* repaired here:
  the check finds them.
- An equation is stored as ``Eq(lhs, rhs)`` with the symbol it is read as solving for.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.newton import (
    C_L,
    C_R,
    C_delta,
    J,
    J_w,
    L,
    M,
    x_dd,
    x_WL_d,
    x_WL_dd,
    x_WR_dd,
    y_dd,
)
from sbr_codegen.derivation.symbols import (
    M_R,
    M_W,
    D,
    J_v,
    K_e,
    K_m,
    L_r,
    R,
    f_dl,
    f_dp,
    f_dr,
    g,
    r,
)

th, th_d, th_dd = S.theta_p, S.theta_p_dot, S.theta_p_ddot
x_d, x_ddot = S.x_wm_dot, S.x_wm_ddot
de, de_d, de_dd = S.delta, S.delta_dot, S.delta_ddot
sin, cos, tan, sec, tanh = sp.sin, sp.cos, sp.tan, sp.sec, sp.tanh


@dataclass(frozen=True)
class Printed:
    name: str
    equation: str
    expr: sp.Expr  # an expression, or an Eq(lhs, rhs)
    solved_for: sp.Symbol | None = None
    #: Printed items derived from this one (misprint triage: if they all match, the
    #: paper's later steps used a correct form and this one is a misprint).
    downstream: tuple[str, ...] = ()


# --- Coefficient terms of Eqs 52-53 ---------------------------------------------------
A = J_v * M + 3 * J_v * M_W + M**2 * L**2 * sin(th) ** 2 + M * L_r**2 * M_R / 3 \
    + 3 * M * L**2 * M_W + M_W * L_r**2 * M_R
B1 = (M + 3 * M_W) * (1 + sin(th) ** 2) + M * L * cos(th) / R
C1 = M * L * sin(th) * ((M + 3 * M_W) * g - M * L * cos(th) * th_d**2)
B2 = (J_v + M * L**2 + L_r**2 * M_R / 3) / R + M * L * cos(th) * (1 + sin(th) ** 2)
C2 = M * L * sin(th) * ((J_v + M * L**2 + L_r**2 * M_R / 3) * th_d**2 - M * L * g * cos(th))
M1 = K_m / r
M2 = 2 * K_m * K_e / (R * r)
D_theta = M * L * cos(th) * (f_dl + f_dr) - 3 * L * M_W * f_dp * cos(th)
D_x = f_dp * (J_v + M * L**2 * sin(th) ** 2 + L_r**2 * M_R / 3) \
    + f_dl * (J_v + M * L**2 + L_r**2 * M_R / 3) + f_dr * (J_v + M * L**2 + L_r**2 * M_R / 3)
# --- Eq 58 ----------------------------------------------------------------------------
A3 = 2 * R * D * M + 18 * R * D * M_W * sec(de) ** 2
B3 = 36 * R * D * M_W * sec(de) ** 2 * tan(de) * de_d**2
M3 = K_m * K_e / (R * r) * D * sec(de) ** 2
D_delta = 12 * R * (f_dl - f_dr)
# --- Eqs 69-70 (D_theta = 0 and D_delta = 0 assumed there) -------------------------------
D1 = C1 / A + B1 * M2 / A * x_d
E1 = B1 * M1 / A
D3 = -12 * M3 / A3 * de_d - B3 / A3
E3 = 12 * M1 / A3

S_theta = (th_d - S.theta_d_dot) + S.a_theta * (th - S.theta_d)  # Eq 61
S_delta = (de_d - S.delta_d_dot) + S.a_delta * (de - S.delta_d)  # Eq 62

_COEFFS = ("A", "B1", "C1", "B2", "C2", "M1", "M2", "D_theta", "D_x")
_YAW = ("A3", "B3", "M3", "D_delta")

def _closed(equation: str, **forms: sp.Expr) -> list[Printed]:
    """The coefficient terms printed below one equation."""
    return [Printed(name, equation, expr) for name, expr in forms.items()]


ITEMS: tuple[Printed, ...] = (
    # Closed forms: the end of the chain (nothing printed downstream to vouch for them).
    *_closed("52", A=A, B1=B1, C1=C1), *_closed("53", B2=B2, C2=C2),
    *_closed("52", M1=M1, M2=M2, D_theta=D_theta), *_closed("53", D_x=D_x),
    *_closed("58", A3=A3, B3=B3, M3=M3, D_delta=D_delta),
    Printed("theta_p_ddot", "52",
            C1 / A + B1 * M2 / A * x_d - B1 * M1 / A * S.v_theta - D_theta / A),
    Printed("x_wm_ddot", "53",
            C2 / A - B2 * M2 / A * x_d + B2 * M1 / A * S.v_theta + D_x / A),
    Printed("delta_ddot", "58",
            12 * M1 / A3 * S.v_delta - 12 * M3 / A3 * de_d - B3 / A3 + D_delta / A3),
    Printed("D1", "69", D1),
    Printed("E1", "69", E1),
    Printed("D3", "70", D3),
    Printed("E3", "70", E3),
    Printed("v_theta", "69",
            (S.K_theta * tanh(S_theta) + D1 - S.theta_d_ddot + S.a_theta * (th_d - S.theta_d_dot))
            / E1),
    Printed("v_delta", "70",
            (-S.K_delta * tanh(S_delta) - D3 + S.delta_d_ddot - S.a_delta * (de_d - S.delta_d_dot))
            / E3),
    Printed("v_l", "50", (S.v_theta + S.v_delta) / 2),
    Printed("v_r", "51", (S.v_theta - S.v_delta) / 2),
    # Printed intermediates.
    Printed("eq32", "32",
            sp.Eq(J * th_dd, M * L * (y_dd * sin(th) - x_dd * cos(th)) + M * g * L * sin(th)
                  + f_dp * cos(th) - (C_L + C_R) * (1 + sin(th) ** 2)),
            th_dd, downstream=("eq36",)),
    # Eqs 33-34 are the right-hand sides of "x_ddot cos(theta_p) = ..." and
    # "y_ddot sin(theta_p) = ...".
    Printed("eq33", "33",
            -L * sin(th) * cos(th) * th_d**2 + L * cos(th) ** 2 * th_dd + x_ddot * cos(th),
            downstream=("eq35",)),
    Printed("eq34", "34", -L * sin(th) * cos(th) * th_d**2 - L * sin(th) ** 2 * th_dd,
            downstream=("eq35",)),
    Printed("eq35", "35", -L * th_dd - x_ddot * cos(th), downstream=("eq36",)),
    Printed("eq36", "36",
            sp.Eq((M_R * L_r**2 / 3 + J_v + M * L**2) * th_dd + M * L * x_ddot * cos(th),
                  M * g * L * sin(th) + f_dp * L * cos(th) - (C_L + C_R) * (1 + sin(th) ** 2)),
            th_dd, downstream=_COEFFS),
    Printed("eq38", "38", (C_L * R - J_w * x_WL_dd) / R**2, downstream=("eq40",)),
    Printed("eq40", "40",
            sp.Eq(2 * M_W * x_ddot, -M * x_dd + f_dp + (C_L + C_R) / R
                  - 2 * J_w * x_ddot / R**2 + f_dl + f_dr), x_ddot, downstream=("eq42",)),
    Printed("eq41", "41", L * cos(th) * th_dd - L * sin(th) * th_d**2 + x_ddot,
            downstream=("eq42",)),
    Printed("eq42", "42",
            sp.Eq(3 * (M_W + M) * x_ddot, M * L * sin(th) * th_d**2 - M * L * cos(th) * th_dd
                  + (C_L + C_R) / R), x_ddot, downstream=_COEFFS),
    Printed("eq46", "46", K_m * S.v_l / r - K_m * K_e * x_WL_d / (r * R),
            downstream=("eq48", "eq49")),
    Printed("eq48", "48", K_m / r * S.v_theta - 2 * K_m * K_e / (R * r) * x_d,
            downstream=("M1", "M2")),
    Printed("eq49", "49", K_m / r * S.v_delta - K_m * K_e / (R * r) * (D * sec(de) ** 2 * de_d),
            downstream=("M3",)),
    Printed("eq54", "54", C_L / R - x_WL_dd * (J_w / R**2 + M_W) + f_dl,
            downstream=("eq56",)),
    Printed("eq56", "56",
            C_delta / R - (x_WL_dd - x_WR_dd) * (J_w / R**2 + M_W) + f_dl - f_dr,
            downstream=_YAW),
    Printed("eq57", "57", 2 * sec(de) ** 2 * tan(de) * de_d**2 * D + sec(de) ** 2 * D * de_dd,
            downstream=_YAW),
)

#: The misprints this project has documented (ERRATA.md gives each in full). The check
#: decides misprints by itself; this list only says which of them are known, so that a
#: new, undocumented difference makes `sbr-codegen diff` exit 1.
DOCUMENTED_ERRATA: dict[str, str] = {
    "eq32": "f_dp cos(theta_p) lacks the moment arm L (Eq 36 has f_dp L cos(theta_p))",
    "eq42": "3 (M_W + M) should be (3 M_W + M), and f_dp + f_dl + f_dr are dropped",
}

BY_NAME: dict[str, Printed] = {p.name: p for p in ITEMS}
