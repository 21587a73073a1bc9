"""The collected rows (codegen/collected.py) against the derivation's: the EKF's at d = 0,
the closed loop's plant step's with the disturbance; and each control law's voltages.

The collected form is an exact rearrangement: evaluated in 40-digit arithmetic at physical
points it equals the rows as derived to far below double precision, and its structure is
what makes it cheap (coefficients free of the state, cos of degree <= 1 after
sin^2 + cos^2 = 1).
"""

import mpmath
import numpy as np
import pytest
import sympy as sp

from sbr_codegen.codegen.collected import (
    collected_law,
    collected_rows,
    rider_lumps,
    undisturbed_rows,
)
from sbr_codegen.codegen.models import MODELS, geometry
from sbr_codegen.derivation import controllers
from sbr_codegen.derivation import symbols as S
from tests.points import physical_points

N = 40


@pytest.fixture(scope="module", params=["ekf", "plant"])
def rows(request):
    """(derived rows, collected rows, coefficients, disturbance values): the EKF's at d = 0,
    the plant step's with d as a variable."""
    derived = MODELS["paper"].x_dot()
    lumps = rider_lumps(geometry())
    if request.param == "ekf":
        return (derived, *undisturbed_rows(derived, S.STATE, lumps), False)
    return (derived, *collected_rows(derived, S.STATE, lumps, (*S.INPUT, *S.DISTURBANCE)),
            True)


def test_collected_rows_equal_the_derived_rows(rows):
    derived, collected, coefficients, disturbed = rows
    args = (*S.STATE, *S.INPUT, *S.PARAMS, *S.DISTURBANCE)
    no_d = {} if disturbed else {d: 0 for d in S.DISTURBANCE}
    want = sp.lambdify(args, [e.subs(no_d) for e in derived], "mpmath")
    got = sp.lambdify(args, [e.subs(coefficients) for e in collected], "mpmath")
    pts = physical_points(N, seed=31)
    worst = 0
    with mpmath.workdps(40):
        for i in range(N):
            values = [mpmath.mpf(float(v)) for v in
                      (*pts["x"][i], *pts["u"][i], *pts["p"][i], *pts["d"][i])]
            for a, b in zip(got(*values), want(*values), strict=True):
                worst = max(worst, abs(a - b) / max(abs(b), mpmath.mpf(1)))
    # 40 digits evaluate both forms far below double precision: an exact rearrangement
    # leaves ~1e-38, a wrong term (or coefficient) leaves ~1e-3 or more.
    assert worst < 1e-30, worst


def test_coefficients_carry_no_state_and_cos_enters_at_degree_one(rows):
    _, collected, coefficients, _ = rows
    state = set(S.STATE) | set(S.INPUT) | set(S.DISTURBANCE)
    for kappa, expr in coefficients.items():
        assert not expr.free_symbols & state, (kappa, expr)
    c = sp.Symbol("c")
    for row in collected:
        num, den = sp.fraction(row)
        for part in (num, den):
            assert sp.degree(sp.expand(part.subs(sp.cos(S.theta_p), c)), c) <= 1, part


@pytest.mark.parametrize("name", controllers.names())
def test_collected_law_equals_the_law_as_derived(name):
    """Each law's voltages in the collected form (SMC: Eqs 69-70, its tanh of the surfaces a
    polynomial variable) equal the law as derived, at 40 digits, at physical points with
    random references and gains."""
    law = controllers.laws()[name]
    collected, coefficients = collected_law((law.v_theta, law.v_delta), law.gains,
                                            rider_lumps(geometry()))
    args = (*S.STATE, *S.REFERENCE, *S.PARAMS, *law.gains)
    want = sp.lambdify(args, [law.v_theta, law.v_delta], "mpmath")
    got = sp.lambdify(args, [e.subs(coefficients) for e in collected], "mpmath")
    pts = physical_points(N, seed=37)
    rng = np.random.default_rng(37)
    ref = rng.uniform(-0.5, 0.5, (N, len(S.REFERENCE)))
    gains = rng.uniform(0.1, 5.0, (N, len(law.gains)))
    worst = 0
    with mpmath.workdps(40):
        for i in range(N):
            values = [mpmath.mpf(float(v)) for v in
                      (*pts["x"][i], *ref[i], *pts["p"][i], *gains[i])]
            for a, b in zip(got(*values), want(*values), strict=True):
                worst = max(worst, abs(a - b) / max(abs(b), mpmath.mpf(1)))
    # As for the rows: an exact rearrangement leaves ~1e-38, a wrong term ~1e-3 or more.
    assert worst < 1e-30, worst


def test_the_smc_law_is_collected_into_one_fraction_per_voltage():
    """The SMC's voltages come out as N / D with coefficients free of the state, the
    reference and the gains (computed once per call), not as derived (Eqs 69-70: one
    division per term)."""
    law = controllers.laws()["smc"]
    collected, coefficients = collected_law((law.v_theta, law.v_delta), law.gains,
                                            rider_lumps(geometry()))
    assert coefficients
    variables = set(S.STATE) | set(S.REFERENCE) | set(law.gains)
    for kappa, expr in coefficients.items():
        assert not expr.free_symbols & variables, (kappa, expr)
    for v in collected:
        assert len(v.atoms(sp.tanh)) == 1


def test_a_law_that_is_no_polynomial_is_kept_as_given():
    """|theta_p| is no polynomial atom: such a law is translated as written."""
    v = sp.Abs(S.theta_p) * S.theta_p_dot
    assert collected_law((v, -v), (), rider_lumps(geometry())) == ([v, -v], {})


@pytest.mark.parametrize("row", [
    sp.cos(S.theta_p) ** 2 * sp.sin(S.theta_p) / (S.M_R + 1),  # sin in N only
    sp.cos(S.theta_p) ** 2 / (2 + sp.sin(S.theta_p)),  # sin in D only
], ids=["sin-in-numerator", "sin-in-denominator"])
def test_a_sin_in_either_part_brings_cos_to_degree_one_in_both(row):
    """sin^2 + cos^2 = 1 is applied to N and D together whenever either holds sin of the
    state (the paper's rows have it in both; a made-up row here in one only), and the
    collected row is still the row."""
    (collected,), coefficients = collected_rows([row], S.STATE, {}, S.INPUT)
    c = sp.Symbol("c")
    for part in sp.fraction(collected):
        assert sp.degree(sp.expand(part.subs(sp.cos(S.theta_p), c)), c) <= 1, part
    assert sp.simplify(collected.subs(coefficients) - row) == 0
