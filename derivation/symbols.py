"""The one table of symbols, nominal values and units, and the ordered vectors.

Every physical constant of the paper's nomenclature is a SymPy symbol here with its
unit, the paper's symbol and its nominal value. Nothing else in the project types a
number of the paper: expressions are built from these symbols, and numeric code takes
the nominal values from :data:`NOMINAL` (or from the generated ``PARAM_NAMES`` order).

Argument order of every generated function comes from the tuples at the bottom of
this file (``STATE``, ``INPUT``, ``DISTURBANCE``, ``PARAMS``, ...), never from
``free_symbols``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class Constant:
    """One row of the nomenclature: symbol, nominal value, unit, meaning."""

    symbol: sp.Symbol
    nominal: float
    unit: str
    paper: str
    meaning: str

    @property
    def name(self) -> str:
        return self.symbol.name


def _c(name: str, nominal: float, unit: str, paper: str, meaning: str) -> Constant:
    return Constant(sp.Symbol(name, positive=True), nominal, unit, paper, meaning)


def _c0(name: str, nominal: float, unit: str, paper: str, meaning: str) -> Constant:
    # Non-negative (may be zero): the rider may be absent, friction may vanish.
    return Constant(sp.Symbol(name, nonnegative=True), nominal, unit, paper, meaning)


def _cr(name: str, nominal: float, unit: str, paper: str, meaning: str) -> Constant:
    # Real, of either sign (an angle that may point either way).
    return Constant(sp.Symbol(name, real=True), nominal, unit, paper, meaning)


# Nomenclature and acronyms table of the paper (Table 8), plus Eqs 25 and 27.
TABLE: tuple[Constant, ...] = (
    _c("R", 0.2, "m", "R", "wheel radius"),
    _c("D", 0.48, "m", "D", "lateral distance between the wheels' contact patches"),
    _c("g", 9.8, "m/s^2", "g", "acceleration due to gravity"),
    # Not in the paper (flat indoor floors); its outdoor future work needs it. The free-body
    # diagram's frame is the ground's: x along the slope, y normal to it, so theta_p is
    # measured from the ground's normal and gravity has the components -g sin(alpha_slope)
    # along x and -g cos(alpha_slope) along y (nominal 0: the paper's flat floor).
    _cr("alpha_slope", 0.0, "rad", "-", "ground inclination along the travel (uphill +)"),
    _c("M_W", 3.0, "kg", "M_W", "mass of one wheel"),
    _c("M_V", 30.0, "kg", "M_V", "mass of the chassis (robot)"),
    _c("h", 1.03, "m", "h", "height of the chassis"),
    _c("J_v", 1.49, "kg m^2", "J_v", "chassis moment of inertia (Eq 25; 3 J_v = 4.47 in A)"),
    _c("K_e", 0.1, "V s/rad", "K_e", "motor back-EMF constant"),
    _c("K_m", 0.1, "N m/A", "K_m", "motor torque constant"),
    _c0("K_f", 0.0, "N m s/rad", "K_f", "motor viscous friction constant (paper: 0)"),
    _c("r", 1.0, "ohm", "r", "motor armature resistance"),
    # The paper's Table 8 gives L_i = 0 and Eq 43 assumes it: its model has no L_i (the
    # current is algebraic in voltage and speed). The model variant paper_inductance
    # (derivation/inductance.py) keeps Eq 30's L_i di/dt, with the currents as two states.
    _c0("L_i", 0.0, "H", "L_i", "motor armature inductance (Eq 30; the paper: 0, Eq 43)"),
    _c("c_R", 0.55, "1", "0.55", "rider COG height as a fraction of L_r (Eq 27)"),
    _c0("M_R", 80.0, "kg", "M_R", "rider mass (nominal; estimated by the EKF)"),
    _c0("L_r", 1.8, "m", "L_r", "rider height (nominal; estimated by the EKF)"),
    # Not in the table of the paper, whose Section 2 places the IMU "in the center of robot's
    # chassis": half the chassis height h above the axle (0.515 m), along the chassis axis.
    # Only a sensor set that reads an accelerometer uses it (derivation/sensors/).
    _c("h_imu", 0.515, "m", "-", "height of the IMU above the axle, along the chassis axis"),
    # Not in the paper either: the IMU's board is mounted square to the chassis only as far
    # as its bracket is, and a small pitch of its axes relative to the chassis's (positive
    # forward, the sense of theta_p) is what a robot's accelerometer sees as a tilt it does
    # not have; nominal 0, the paper's IMU "in the center of robot's chassis" with the
    # chassis's axes. Only a sensor set that reads the IMU's axes uses it; a log's batch
    # fit identifies it (replay --fit theta_offset).
    _cr("theta_offset", 0.0, "rad", "-",
        "IMU mounting offset: its axes pitched forward of the chassis's, about the axle"),
)

_BY_NAME = {c.name: c for c in TABLE}

#: Every row's symbol is a module attribute of its name (``symbols.K_m``), so a row added to
#: the table is usable at once (``from sbr_codegen.derivation.symbols import K_m``).
globals().update({c.name: c.symbol for c in TABLE})

#: Nominal values by name (the rider at 80 kg, 1.8 m).
NOMINAL: dict[str, float] = {c.name: c.nominal for c in TABLE}

# ---------------------------------------------------------------------------
# Time-varying quantities (functions of t in the free-body equations).
# ---------------------------------------------------------------------------
t = sp.Symbol("t", real=True)
theta_p_f = sp.Function("theta_p")(t)  # pitch angle
x_wm_f = sp.Function("x_wm")(t)  # mean wheel travel, Eq 20
delta_f = sp.Function("delta")(t)  # yaw angle, Eq 22

# Plain symbols used for the state once time derivatives are replaced.
theta_p, theta_p_dot, x_wm, x_wm_dot, delta, delta_dot = sp.symbols(
    "theta_p theta_p_dot x_wm x_wm_dot delta delta_dot", real=True
)
theta_p_ddot, x_wm_ddot, delta_ddot = sp.symbols("theta_p_ddot x_wm_ddot delta_ddot", real=True)
v_theta, v_delta, v_l, v_r = sp.symbols("v_theta v_delta v_l v_r", real=True)
f_dp, f_dl, f_dr = sp.symbols("f_dp f_dl f_dr", real=True)
# The armature currents of the left and right motor (Eq 30), states of paper_inductance only.
i_L, i_R, i_L_dot, i_R_dot = sp.symbols("i_L i_R i_L_dot i_R_dot", real=True)

# Reference and controller gains (Eqs 59-64).
theta_d, theta_d_dot, theta_d_ddot = sp.symbols("theta_d theta_d_dot theta_d_ddot", real=True)
delta_d, delta_d_dot, delta_d_ddot = sp.symbols("delta_d delta_d_dot delta_d_ddot", real=True)
K_theta, a_theta, K_delta, a_delta = sp.symbols("K_theta a_theta K_delta a_delta", positive=True)

# ---------------------------------------------------------------------------
# Ordered vectors: the one declaration of every generated function's argument order.
# ---------------------------------------------------------------------------
STATE = (theta_p, theta_p_dot, x_wm, x_wm_dot, delta, delta_dot)
STATE_DOT = (theta_p_dot, theta_p_ddot, x_wm_dot, x_wm_ddot, delta_dot, delta_ddot)
#: The two states paper_inductance appends to STATE (its state is STATE + CURRENTS).
CURRENTS = (i_L, i_R)
CURRENTS_DOT = (i_L_dot, i_R_dot)
INPUT = (v_theta, v_delta)
DISTURBANCE = (f_dp, f_dl, f_dr)
PARAMS = tuple(c.symbol for c in TABLE)
#: The rider, estimated by the EKF: appended to the state, xa = x + (M_R, L_r).
ESTIMATED = (_BY_NAME["M_R"].symbol, _BY_NAME["L_r"].symbol)
REFERENCE = (theta_d, theta_d_dot, theta_d_ddot, delta_d, delta_d_dot, delta_d_ddot)
GAINS = (K_theta, a_theta, K_delta, a_delta)


def names(vec: tuple[sp.Symbol, ...]) -> tuple[str, ...]:
    """Names of an ordered symbol vector (the generated code's labels)."""
    return tuple(s.name for s in vec)


def constant(name: str) -> Constant:
    """The table row called ``name`` (KeyError names the unknown constant)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown constant {name!r}; known: {', '.join(_BY_NAME)}") from None


def nominal_subs() -> dict[sp.Symbol, float]:
    """Substitution map symbol -> nominal value (for numeric spot checks)."""
    return {c.symbol: c.nominal for c in TABLE}
