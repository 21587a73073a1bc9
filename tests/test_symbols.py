"""The one table of constants against the paper's nomenclature (Table 8, Eqs 25 and 27):
values, units, assumptions, and the lookups the rest of the project uses."""

import pytest
import sympy as sp

from sbr_codegen.derivation import symbols as S

#: name -> (nominal, unit) as the paper's nomenclature gives them; K_f and L_i are 0 in the
#: paper (L_i by Eq 43's assumption, Table 8).
PAPER = {"R": (0.2, "m"), "D": (0.48, "m"), "g": (9.8, "m/s^2"), "M_W": (3.0, "kg"),
         "M_V": (30.0, "kg"), "h": (1.03, "m"), "J_v": (1.49, "kg m^2"),
         "K_e": (0.1, "V s/rad"), "K_m": (0.1, "N m/A"), "K_f": (0.0, "N m s/rad"),
         "r": (1.0, "ohm"), "L_i": (0.0, "H"), "c_R": (0.55, "1"), "M_R": (80.0, "kg"),
         "L_r": (1.8, "m")}
#: constants beyond the paper's nomenclature: name -> (nominal, unit); the nominal value is
#: the paper's situation (alpha_slope: its flat floor), the paper symbol "-".
BEYOND = {"alpha_slope": (0.0, "rad"), "h_imu": (0.515, "m"), "theta_offset": (0.0, "rad")}
#: constants that may be zero: no rider, no friction, no inductance; and of either sign: a
#: slope, the IMU's mounting offset
MAY_BE_ZERO = {"K_f", "L_i", "M_R", "L_r"}
EITHER_SIGN = {"alpha_slope", "theta_offset"}


def test_table_is_the_papers_nomenclature():
    assert {c.name: (c.nominal, c.unit) for c in S.TABLE} == PAPER | BEYOND
    assert all(c.meaning and c.paper for c in S.TABLE)
    assert [c.name for c in S.TABLE if c.paper == "-"] == list(BEYOND)
    assert S.NOMINAL == {n: v for n, (v, _) in (PAPER | BEYOND).items()}


def test_the_imu_sits_at_the_centre_of_the_chassis():
    """Section 2: "An inertial measurement unit (IMU) is embedded in the center of robot's
    chassis": half the chassis height above the axle."""
    assert S.NOMINAL["h_imu"] == S.NOMINAL["h"] / 2


@pytest.mark.parametrize("c", S.TABLE, ids=lambda c: c.name)
def test_assumptions_let_sympy_simplify_only_what_holds(c):
    """A constant that may be zero is nonnegative, an angle of either sign real; every
    other is positive."""
    if c.name in EITHER_SIGN:
        assert c.symbol.is_real is True and c.symbol.is_nonnegative is None
        assert c.symbol == sp.Symbol(c.name, real=True)
        return
    assert c.symbol.is_nonnegative is True and c.symbol.is_real is True
    assert c.symbol.is_positive is (None if c.name in MAY_BE_ZERO else True)
    assert c.symbol == sp.Symbol(c.name, **({"nonnegative": True} if c.name in MAY_BE_ZERO
                                            else {"positive": True}))


def test_lookups():
    assert S.constant("J_v").nominal == 1.49 and S.constant("J_v").symbol is S.J_v
    with pytest.raises(KeyError) as err:
        S.constant("J_w")
    assert err.value.args[0] == ("unknown constant 'J_w'; known: R, D, g, alpha_slope, M_W, "
                                 "M_V, h, J_v, K_e, K_m, K_f, r, L_i, c_R, M_R, L_r, h_imu, "
                                 "theta_offset")
    assert S.names(S.STATE) == ("theta_p", "theta_p_dot", "x_wm", "x_wm_dot", "delta",
                                "delta_dot")
    assert S.nominal_subs() == {S.constant(n).symbol: v for n, (v, _) in
                                (PAPER | BEYOND).items()}
    assert [c.name for c in S.TABLE] == list(S.names(S.PARAMS))
