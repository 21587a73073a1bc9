"""The robot on a slope (derivation/slope.py): the equilibrium the models' own equations give,
stated in closed form and derived exactly; the slope case file's pitch reference is that
equilibrium for its rider; and the closed loop finds it: ESMC, whose EKF learns the rider,
holds the equilibrium pitch at the holding voltage (plus the back-EMF of the speed it
coasts at), ELQR comes to rest there."""

import math

import numpy as np
import pytest
import sympy as sp

from sbr_codegen.derivation import lagrange, newton, slope
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.check import is_zero
from sbr_codegen.runtime import load, simulate
from sbr_codegen.runtime.scenario import case_path, load_case

SLOPE_CASE = case_path(1).parent / "slope5.toml"


@pytest.fixture(scope="module")
def equilibria():
    return {"paper": slope.condition(newton.state_derivative()),
            "lagrangian": slope.condition(lagrange.state_derivative("absolute")),
            "lagrangian_relative": slope.condition(lagrange.state_derivative("relative"))}


@pytest.mark.parametrize("model", ["paper", "lagrangian", "lagrangian_relative"])
def test_the_derived_condition_is_the_stated_closed_form(equilibria, model):
    """The factor of a_1 b_2 - a_2 b_1 carrying the slope is a constant multiple of the
    module's closed form (exact: trigonometric expansion, then a polynomial remainder)."""
    stated = slope.CONDITION["paper" if model == "paper" else "lagrangian"]
    derived = equilibria[model].condition
    ratio = sp.cancel(sp.expand_trig(derived) / sp.expand_trig(stated))
    assert ratio.is_number and ratio != 0
    assert is_zero(sp.expand_trig(derived - ratio * stated))


def test_on_the_flat_floor_the_equilibrium_is_the_upright_at_no_voltage(equilibria):
    values = {c.symbol: c.nominal for c in S.TABLE}  # alpha_slope = 0
    for eq in equilibria.values():
        theta = slope.pitch(eq, values)
        assert theta == 0.0 and type(theta) is float  # a plain float: prints as a number
        assert float(eq.v_theta.subs(values).subs(S.theta_p, theta)) == 0.0


def test_the_lagrangian_equilibrium_leans_past_the_vertical_by_the_holding_torque(equilibria):
    """theta* = alpha + asin(R (M + 2 M_W) sin(alpha) / (M L)) by hand, and the holding
    voltage carries the whole robot's weight along the slope: 2 K_m/r v = R (M + 2 M_W) g
    sin(alpha) (both wheels, Eq 46)."""
    v = {c.symbol: c.nominal for c in S.TABLE} | {S.M_R: 200.0, S.L_r: 3.0,
                                                  S.alpha_slope: math.radians(5)}
    num = {c.name: float(v[c.symbol]) for c in S.TABLE}
    M = num["M_R"] + num["M_V"]
    ML = num["M_V"] * num["h"] / 2 + num["M_R"] * num["c_R"] * num["L_r"]
    hold = num["R"] * (M + 2 * num["M_W"]) * math.sin(num["alpha_slope"])
    theta = slope.pitch(equilibria["lagrangian"], v)
    assert theta == pytest.approx(num["alpha_slope"] + math.asin(hold / ML), rel=1e-14)
    volts = float(equilibria["lagrangian"].v_theta.subs(v).subs(S.theta_p, theta))
    assert volts * num["K_m"] / num["r"] == pytest.approx(hold * num["g"], rel=1e-12)


def test_the_slope_case_asks_for_the_paper_models_equilibrium(equilibria):
    sc = load(SLOPE_CASE)
    values = dict(zip(S.PARAMS, sc.plant_params(), strict=True))
    assert sc.reference.theta_pd == pytest.approx(slope.pitch(equilibria["paper"], values),
                                                  abs=1e-15)
    assert math.degrees(values[S.alpha_slope]) == pytest.approx(5.0, rel=1e-15)
    assert (sc.rider.M_R, sc.rider.L_r) == (load_case(1).rider.M_R, load_case(1).rider.L_r)


def test_the_closed_loop_holds_the_equilibrium(equilibria):
    """60 s on the slope at the upper limit. ESMC (its EKF converges to the true rider, so
    its law is the plant's model) ends at theta* to rounding, coasting at a constant speed
    (the SMC has no speed feedback: every speed is an equilibrium at theta*) with
    v_theta = v* + (2 K_e / R) x_wm_dot, Eq 48's back-EMF; ELQR, with position feedback,
    comes to rest there at v*."""
    sc = load(SLOPE_CASE)
    values = dict(zip(S.PARAMS, sc.plant_params(), strict=True))
    theta = slope.pitch(equilibria["paper"], values)
    v_star = float(equilibria["paper"].v_theta.subs(values).subs(S.theta_p, theta))
    emf = 2 * float(values[S.K_e]) / float(values[S.R])
    esmc = simulate(sc, "ESMC")
    x, v = esmc.x[-1], esmc.u[-1, 0]
    assert esmc.fell_at is None
    assert x[0] == pytest.approx(theta, abs=1e-12)
    assert abs(x[3]) > 0.1  # it coasts
    assert v - emf * x[3] == pytest.approx(v_star, abs=1e-9)
    elqr = simulate(sc, "ELQR")
    x, v = elqr.x[-1], elqr.u[-1, 0]
    # still converging at 60 s: the slowest closed-loop pole (~0.3 1/s) leaves ~1e-7
    assert x[0] == pytest.approx(theta, abs=1e-6) and abs(x[3]) < 1e-5
    assert v == pytest.approx(v_star, rel=1e-5)
    # the metrics measure the pitch against the reference: settled about theta*
    from sbr_codegen.studies.reproduce.cases import controller_metrics

    assert controller_metrics(esmc, sc)["steady_state_error"] < 1e-9
    assert np.isfinite(v_star) and v_star > 400  # the paper's weak motors: 403 V to hold


def test_the_online_summary_measures_the_pitch_against_its_reference():
    """The compiled rollout's summary (what a sweep keeps) and the metrics of the kept
    series agree on a slope, where theta_Pd is not 0 (5 s of ESMC on the slope case)."""
    from sbr_codegen.runtime import metrics, sim
    from sbr_codegen.studies.reproduce.cases import controller_metrics

    sc = load(SLOPE_CASE).with_changes(duration=5.0)
    full = controller_metrics(simulate(sc, "ESMC"), sc)
    s = sim.summarize(sc, "ESMC")
    summary = metrics.summary_metrics(s, None, Ts=sc.simulation.Ts,
                                      settle_band=sc.simulation.settle_band,
                                      skip=sc.simulation.skip)
    assert summary["max_abs_theta_after_skip"] == full["max_abs_theta_after_skip"]
    # against theta_Pd (~theta*): |theta_p| alone would be at least theta* at the end
    assert full["max_abs_theta_after_skip"] < sc.reference.theta_pd


def test_rows_not_linear_in_the_voltage_or_without_one_slope_factor_are_refused():
    """condition() relies on the rest rows being linear in v_theta and on one factor of
    a_1 b_2 - a_2 b_1 carrying the slope: a model breaking either is refused by name
    (only the pitch and travel rows, x_dot[1] and x_dot[3], are read)."""
    v, th, a = S.v_theta, S.theta_p, S.alpha_slope
    quadratic = [0, v ** 2 + th, 0, v]  # theta_p_ddot with v_theta^2: not linear
    with pytest.raises(ValueError, match="not linear in v_theta at rest"):
        slope.condition(quadratic)
    no_slope = [0, v + th, 0, v]  # a_1 b_2 - a_2 b_1 = theta_p: no factor with alpha
    with pytest.raises(ValueError, match="one factor carrying the slope, found 0"):
        slope.condition(no_slope)
    two = [0, v + sp.sin(a) * (th - a), 0, v * sp.cos(a)]  # sin, cos, theta_p - alpha
    with pytest.raises(ValueError, match="one factor carrying the slope, found 3"):
        slope.condition(two)


def test_newtons_method_gives_up_after_fifty_steps():
    """No pitch satisfies 2 + sin(theta_p) = 0: Newton's method stops with a one-line error
    instead of returning a point that is not an equilibrium. It is given 50 steps: at a
    double root, (theta_p - r)^2, it converges linearly (each step half the last), so from
    the flat floor's start (alpha = 0) r = 1 rad is reached at the 50th step (the first
    below 1e-15) and r = 1.5 rad would need a 51st."""
    values = {c.symbol: c.nominal for c in S.TABLE}
    assert values[S.alpha_slope] == 0
    with pytest.raises(ValueError, match="did not converge on the equilibrium pitch"):
        slope.pitch(slope.Equilibrium(2 + sp.sin(S.theta_p), S.theta_p), values)
    near = slope.pitch(slope.Equilibrium((S.theta_p - 1) ** 2, S.theta_p), values)
    assert near == pytest.approx(1.0, abs=1e-14)  # the error left: the last step's, < 1e-15
    with pytest.raises(ValueError, match="did not converge"):
        slope.pitch(slope.Equilibrium((S.theta_p - 1.5) ** 2, S.theta_p), values)
