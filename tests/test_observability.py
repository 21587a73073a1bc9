"""Observability rank of (x, M_R, L_r) for the paper's and the Lagrangian model, and toys."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from sbr_codegen.derivation import lagrange, newton
from sbr_codegen.derivation import observability as Ob
from sbr_codegen.derivation import symbols as S

MODELS = {
    "newton": newton.state_derivative,
    "lagrange": lagrange.state_derivative,
    "lagrange_relative": lambda: lagrange.state_derivative("relative"),
}
EXPECTED = {"generic": 8, "rest": 6, "no_rider": 7, "yaw_only": 7}
POINTS = Ob.standard_points()
M_R_COL, L_R_COL = len(S.STATE), len(S.STATE) + 1


@pytest.mark.parametrize("point", EXPECTED)
@pytest.mark.parametrize("model", MODELS)
def test_rank_at_standard_points(model, point):
    rank, sv = Ob.observability_rank(MODELS[model](), POINTS[point])
    assert rank == EXPECTED[point]
    assert list(sv) == sorted(sv, reverse=True)
    # A wide gap, so the rank is no artefact of the tolerance: the kept singular values
    # are far above 1e-9 * s_max and the lost ones are exact zeros.
    assert sv[rank - 1] > 1e-7 * sv[0]
    assert np.all(sv[rank:] == 0)


@pytest.mark.parametrize("model", MODELS)
def test_lost_directions_are_the_expected_parameters(model):
    f = MODELS[model]()
    rest = Ob.observability_matrix(f, POINTS["rest"])
    assert np.all(rest[:, [M_R_COL, L_R_COL]] == 0)  # neither parameter shows at rest
    for point in ("no_rider", "yaw_only"):
        O = Ob.observability_matrix(f, POINTS[point])
        assert np.all(O[:, L_R_COL] == 0)  # L_r is invisible ...
        assert np.any(O[:, M_R_COL] != 0)  # ... M_R is not


def test_standard_points():
    nominal = {c.symbol: c.nominal for c in S.TABLE}
    for name, point in POINTS.items():
        assert set(point) == set(S.PARAMS + S.STATE + S.INPUT)
        expected = {**nominal, **({S.M_R: 0.0} if name == "no_rider" else {})}
        assert {s: point[s] for s in S.PARAMS} == expected
    rest, yaw = POINTS["rest"], POINTS["yaw_only"]
    assert all(rest[s] == 0 for s in S.STATE[:2] + S.STATE[3:] + S.INPUT)
    assert all(yaw[s] == 0 for s in (S.theta_p, S.theta_p_dot, S.x_wm_dot, S.v_theta))
    assert yaw[S.delta] != 0 and yaw[S.delta_dot] != 0
    assert all(POINTS["generic"][s] != 0 for s in S.STATE + S.INPUT)


x1, x2, p1, p2 = sp.symbols("x1 x2 p1 p2", real=True)
TOY_POINT = {x1: 0.8, x2: -0.3, p1: 2.0, p2: 0.5}


def _toy_rank(f, order, output=None):
    return Ob.observability_rank(f, TOY_POINT, order, state=(x1, x2), estimated=(p1, p2),
                                 output=output)[0]


@pytest.mark.parametrize("output", [None, [x1]])
def test_unobservable_toy_is_rank_deficient(output):
    # p2 appears nowhere: however many Lie derivatives, one direction of
    # (x1, x2, p1, p2) stays lost (p1 is seen once x2_dot is differentiated).
    for order in (3, 5):
        assert _toy_rank([x2, -p1 * x1], order, output) == 3


def test_observable_toy_is_full_rank_at_the_needed_order():
    # Damped oscillator measured through x1 only: each Lie derivative adds one rank,
    # so full rank needs L_f^3 h (a check that the higher orders are computed right).
    f = [x2, -p1 * x1 - p2 * x2]
    assert [_toy_rank(f, k, [x1]) for k in (0, 1, 2, 3)] == [1, 2, 3, 4]
    assert _toy_rank(f, 2) == 4  # the full state as output needs one order less


def test_lie_derivatives_match_hand_computation():
    # y = x1 for the damped oscillator: L_f^2 h = -p1 x1 - p2 x2 and
    # L_f^3 h = p1 p2 x1 + (p2^2 - p1) x2; their gradients are rows 3 and 4 of O.
    O = Ob.observability_matrix([x2, -p1 * x1 - p2 * x2], TOY_POINT, 3, state=(x1, x2),
                                estimated=(p1, p2), output=[x1])
    xa = (x1, x2, p1, p2)
    lie3 = p1 * p2 * x1 + (p2**2 - p1) * x2
    hand = [[1, 0, 0, 0], [0, 1, 0, 0], [sp.diff(-p1 * x1 - p2 * x2, v) for v in xa],
            [sp.diff(lie3, v) for v in xa]]
    expected = np.array(sp.Matrix(hand).subs(TOY_POINT), dtype=float)
    np.testing.assert_allclose(O, expected, rtol=1e-14, atol=1e-14)


def test_missing_value_is_reported():
    point = dict(POINTS["generic"])
    del point[S.v_theta]
    with pytest.raises(KeyError, match="v_theta"):
        Ob.observability_rank(newton.state_derivative(), point)


def test_explain():
    text = Ob.explain(EXPECTED)
    lines = text.splitlines()
    assert len(lines) == 4
    assert "rank 6 of 8" in lines[1] and "cannot move" in lines[1]
    assert "L_r cannot converge" in lines[2]
    assert "M = M_R + M_V" in lines[3]
    assert "2 direction(s)" in Ob.explain({"elsewhere": 6})
    assert "full rank" in Ob.explain({"elsewhere": 8})


@pytest.mark.parametrize("fn", [sp.sin, sp.cos, sp.tan, sp.sec, sp.csc, sp.cot, sp.sqrt,
                                sp.exp, sp.log, sp.Abs, sp.tanh])
def test_each_function_of_the_model_becomes_the_same_casadi_function(fn):
    """Every SymPy function the conversion maps has the same value in CasADi (at a point
    where each is defined and none is degenerate), so a Lie derivative through it is
    the model's; the only difference allowed is rounding (1e-14 relative)."""
    x = ca.SX.sym("x", 2)
    expr = fn(x1) * x2 if fn is not sp.Abs else fn(x1 - 1.3) * x2
    out = Ob._to_casadi([expr], (x1, x2), x)
    value = float(ca.Function("f", [x], [out])([0.7, -1.9]))
    assert value == pytest.approx(float(expr.subs({x1: 0.7, x2: -1.9})), rel=1e-14)


def test_each_standard_point_is_explained_by_its_own_sentence():
    """The line of each point names it and its rank out of 8 and gives that point's
    meaning (its first and last words), so no point is mislabelled or left unexplained."""
    lines = Ob.explain(EXPECTED).splitlines()
    starts = {"generic": "both M_R and L_r are locally observable",
              "rest": "the parameters are invisible",
              "no_rider": "with M_R = 0 the rider height has no effect",
              "yaw_only": "turning on the spot only sees the total mass"}
    ends = {"generic": "from its height.", "rest": "only grows with Q).",
            "no_rider": "is still observable.", "yaw_only": "but L_r is not."}
    for line, (name, rank) in zip(lines, EXPECTED.items(), strict=True):
        head = f"{name} (rank {rank} of 8): "
        assert line.startswith(head + starts[name]) and line.endswith(ends[name]), line
    assert Ob.explain({"elsewhere": 8}) == ("elsewhere (rank 8 of 8): full rank: the state "
                                            "and both parameters are locally observable.")
    assert Ob.explain({"elsewhere": 6}) == (
        "elsewhere (rank 6 of 8): 2 direction(s) of (x, M_R, L_r) are unobservable here: "
        "the EKF cannot correct the estimate along them from the measurements.")
    assert Ob.explain({"generic": 7}).startswith("generic (rank 7 of 8): 1 direction(s)")


def test_the_default_order_stacks_h_and_its_first_three_lie_derivatives():
    """Without ``order``, O has the rows of h, L_f h, L_f^2 h and L_f^3 h (four blocks of
    the output's length), and the rank's singular values are those of that matrix (the
    audit reports them at the default)."""
    f = [x2, -p1 * x1 - p2 * x2]
    kw = {"state": (x1, x2), "estimated": (p1, p2)}
    O = Ob.observability_matrix(f, TOY_POINT, **kw)
    np.testing.assert_array_equal(O, Ob.observability_matrix(f, TOY_POINT, 3, **kw))
    assert O.shape == (4 * 2, 4)
    _, sv = Ob.observability_rank(f, TOY_POINT, **kw)
    np.testing.assert_array_equal(sv, np.linalg.svd(O, compute_uv=False))


def test_the_yaw_point_is_the_generic_point_with_pitch_and_travel_at_rest():
    """yaw_only differs from generic only where its description says (pitch, pitch rate,
    travel rate and v_theta zero), so the ranks of the two compare one change."""
    at_rest = (S.theta_p, S.theta_p_dot, S.x_wm_dot, S.v_theta)
    generic, yaw = POINTS["generic"], POINTS["yaw_only"]
    assert {s: v for s, v in yaw.items() if s not in at_rest} == \
        {s: v for s, v in generic.items() if s not in at_rest}
