"""Parameters that are zero at nominal (the motor friction K_f): each one non-zero in the
derivation checks, the generated-vs-SymPy comparisons and a closed loop.

The paper takes K_f = 0 and every printed form assumes it, so a test at nominal values
cannot see friction at all. The known answer used here: viscous friction adds to the
back-EMF damping of each wheel. With C = K_m (v - K_e w)/r - K_f w (Eqs 28-31),
C = K_m v/r - (K_m K_e/r + K_f) w, so a model with friction K_f is the same model without
friction and with the back-EMF constant K_e + r K_f / K_m, identically.
"""

import mpmath
import numpy as np
import pytest
import sympy as sp

from sbr_codegen.derivation import check, lagrange, newton
from sbr_codegen.derivation import symbols as S
from sbr_codegen.runtime import compiled as g
from tests.points import physical_points

#: Every constant of the table whose nominal value is zero: a test at nominal values is
#: blind to it. Each needs its known answer below (a new one fails test_every_...).
ZERO_AT_NOMINAL = tuple(c.name for c in S.TABLE if c.nominal == 0)
K_E_WITH_FRICTION = {S.K_e: S.K_e + S.r * S.K_f / S.K_m}
MODELS = {"paper": newton.state_derivative,
          "lagrangian": lambda: lagrange.state_derivative("absolute"),
          "lagrangian_relative": lambda: lagrange.state_derivative("relative")}
ARGS = S.STATE + S.INPUT + S.PARAMS + S.DISTURBANCE


def without_friction_shifted(expr: sp.Expr) -> sp.Expr:
    """``expr`` at K_f = 0 with K_e -> K_e + r K_f / K_m (the known answer)."""
    return expr.subs(S.K_f, 0).subs(K_E_WITH_FRICTION)


#: Each zero-at-nominal constant and where its known answer is checked.
KNOWN_ANSWERS = {"alpha_slope": "tests/test_slope.py (the equilibrium, closed form and closed "
                                "loop), tests/test_lagrange.py (the cart-pole on an incline); "
                                "tests/points.py samples it, so every agreement test sees it",
                 "K_f": "this file (friction is back-EMF damping)",
                 "L_i": "tests/test_inductance.py (the paper's model has no L_i; "
                        "paper_inductance converges to it as L_i -> 0, linearly); "
                        "tests/points.py samples it",
                 "theta_offset": "tests/test_imu_offset.py (at rest the IMU reads the chassis "
                                 "pitched by it; MuJoCo's rotated site; a log's fit recovers "
                                 "it); tests/points.py samples it"}


def test_every_zero_parameter_has_a_known_answer():
    assert ZERO_AT_NOMINAL == tuple(KNOWN_ANSWERS)


@pytest.mark.parametrize("name", ["M2", "M3", "eq48", "eq49", "eq46"])
def test_friction_is_back_emf_damping_in_the_derived_coefficients(name):
    """Eqs 46-49 and the M2, M3 of Eqs 52, 58, exactly (with friction, K_f != 0)."""
    derived = newton.derive()[name]
    assert derived.has(S.K_f)
    assert check.is_zero(derived - without_friction_shifted(derived))
    # the identity is sharp: friction with the other sign breaks it
    assert not check.is_zero(derived.subs(S.K_f, -S.K_f) - without_friction_shifted(derived))


def test_voltage_gain_does_not_see_friction():
    assert not newton.derive()["M1"].has(S.K_f)


def _friction_points(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    pts = physical_points(n, seed)
    out = []
    for i in range(n):
        vals = dict(zip(S.STATE, pts["x"][i], strict=True))
        vals.update(zip(S.INPUT, pts["u"][i], strict=True))
        vals.update(zip(S.PARAMS, pts["p"][i], strict=True))
        vals.update(zip(S.DISTURBANCE, pts["d"][i], strict=True))
        vals.update({S.constant(name).symbol: rng.uniform(0.01, 0.5)
                     for name in ZERO_AT_NOMINAL})
        out.append(vals)
    return out


@pytest.mark.parametrize("model", sorted(MODELS))
def test_whole_model_with_friction_is_the_model_with_more_back_emf(model):
    """All of x_dot, at 30 random physical points with K_f != 0, to 25 digits."""
    x_dot = MODELS[model]()
    with_f = sp.lambdify(ARGS, x_dot, "mpmath")
    shifted = sp.lambdify(ARGS, [without_friction_shifted(e) for e in x_dot], "mpmath")
    zero = sp.lambdify(ARGS, [e.subs(S.K_f, 0) for e in x_dot], "mpmath")
    mpmath.mp.dps = 30
    moved = 0.0
    for vals in _friction_points(30, seed=41):
        args = [mpmath.mpf(vals[a]) for a in ARGS]
        a, b, c = with_f(*args), shifted(*args), zero(*args)
        for ai, bi in zip(a, b, strict=True):
            assert abs(ai - bi) <= mpmath.mpf(10) ** -25 * max(1, abs(ai))
        moved = max(moved, float(abs(a[3] - c[3])))
    assert moved > 1e-3  # friction changes x_wm_ddot: the comparison is not at K_f = 0


@pytest.fixture(scope="module")
def friction_points():
    pts = physical_points(200, seed=43)
    rng = np.random.default_rng(44)
    for name in ZERO_AT_NOMINAL:
        pts["p"][:, g.PARAM_NAMES.index(name)] = rng.uniform(0.01, 0.5, 200)
    return pts


@pytest.mark.parametrize("model", sorted(MODELS))
def test_generated_dynamics_and_jacobians_with_friction(friction_points, model):
    xdot = sp.Matrix(MODELS[model]())
    f = sp.lambdify(ARGS, [xdot, xdot.jacobian(S.STATE), xdot.jacobian(S.INPUT),
                           xdot.jacobian(S.ESTIMATED)], "numpy")
    gen = g.model(model)
    for i in range(len(friction_points["x"])):
        x, u, p, d = (friction_points[k][i] for k in "xupd")
        want = [np.array(m, float) for m in f(*x, *u, *p, *d)]
        got = [gen.dynamics(x, u, p, d), *gen.dynamics_jacobians(x, u, p, d)]
        for a, b in zip(got, want, strict=True):
            assert np.abs(a - b.reshape(a.shape)).max() <= 1e-12 * max(1.0, np.abs(b).max())


def test_generated_smc_with_friction_in_the_controllers_model(friction_points):
    """The SMC law with K_f in p_hat still enforces the reaching law through the SymPy
    model with friction (Eqs 63-64), evaluated independently of the generated code."""
    xdot = sp.lambdify(ARGS, newton.state_derivative(), "numpy")
    rng = np.random.default_rng(45)
    for i in range(100):
        x, p = friction_points["x"][i], friction_points["p"][i]
        ref, gains = rng.uniform(-0.5, 0.5, 6), rng.uniform(0.5, 50, 4)
        v_th, v_de, s_th, s_de, _, _ = g.smc(x, ref, p, gains)
        acc = xdot(*x, v_th, v_de, *p, 0.0, 0.0, 0.0)
        sdot_th = acc[1] - ref[2] + gains[1] * (x[1] - ref[1])
        sdot_de = acc[5] - ref[5] + gains[3] * (x[5] - ref[4])
        assert sdot_th == pytest.approx(-gains[0] * np.tanh(s_th), rel=1e-8, abs=1e-8)
        assert sdot_de == pytest.approx(-gains[2] * np.tanh(s_de), rel=1e-8, abs=1e-8)
