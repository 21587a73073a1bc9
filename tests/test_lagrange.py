"""The Lagrangian model (derivation/lagrange.py) against textbook limits and energy.

Independent of the paper's Newtonian model: nothing here imports derivation.newton.
"""

import numpy as np
import pytest
import sympy as sp
from sympy.core.function import AppliedUndef

from sbr_codegen.derivation import lagrange as La
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.check import is_zero

ALLOWED = set(S.PARAMS + S.STATE + S.INPUT + S.DISTURBANCE)
NO_INPUT = {**{u: 0 for u in S.INPUT}, **{d: 0 for d in S.DISTURBANCE}}


@pytest.mark.parametrize("back_emf", La.BACK_EMF)
def test_vector_order_and_free_symbols(back_emf):
    f = La.state_derivative(back_emf)
    assert len(f) == len(S.STATE_DOT)
    assert [f[0], f[2], f[4]] == [S.theta_p_dot, S.x_wm_dot, S.delta_dot]
    for e in (f[1], f[3], f[5]):
        assert e.free_symbols <= ALLOWED
        assert not e.has(sp.Derivative) and not e.atoms(AppliedUndef)
    assert La.mechanical_energy().free_symbols <= set(S.PARAMS + S.STATE)


def test_unknown_back_emf_is_rejected():
    with pytest.raises(ValueError, match="back_emf"):
        La.state_derivative("sideways")


def test_documented_nominal_inertias():
    nominal = S.nominal_subs()
    documented = {"J_chassis_axle": 9.44675, "J_rider_cog": 21.6, "J_rider_axle": 100.008,
                  "J_pitch": 109.45475, "J_w": 0.06, "J_delta": 2.112}
    for name, value in documented.items():
        assert float(La.INERTIAS[name][0].subs(nominal)) == pytest.approx(value, rel=1e-12)
    assert float(La.INERTIAS["J_paper_eq36"][0].subs(nominal)) == pytest.approx(169.332, abs=1e-3)
    assert all(reason for _, reason in La.INERTIAS.values())


def test_kinetic_energy_carries_the_documented_inertias():
    """The Hessian of E in the rates is the mass matrix: its pitch entry must be the
    documented J_pitch, its travel entry M + 2 (M_W + J_w/R^2), and at delta = 0 its yaw
    entry J_delta + 2 (M_W + J_w/R^2) (D/2)^2 (wheels at the lever D/2)."""
    E = La.mechanical_energy()
    rates = S.STATE[1::2]
    hessian = sp.Matrix(3, 3, lambda i, j: sp.diff(E, rates[i], rates[j]))
    wheel = S.M_W + La.INERTIAS["J_w"][0] / S.R**2
    assert sp.expand(hessian[0, 0] - La.INERTIAS["J_pitch"][0]) == 0
    assert sp.expand(hessian[1, 1] - (S.M_R + S.M_V + 2 * wheel)) == 0
    yaw = La.INERTIAS["J_delta"][0] + 2 * wheel * (S.D / 2) ** 2
    assert sp.expand(hessian[2, 2].subs(S.delta, 0) - yaw) == 0
    assert hessian[0, 2] == hessian[1, 2] == 0


def test_cart_pole_limit_is_exact():
    """Textbook limit: rider absent (M_R = 0), point-mass chassis (J_v = 0), motor off
    (K_m = K_f = 0), no force at the bob (f_dp = 0). The robot is then the classical
    cart-pole: a point mass m = M_V on a massless rod l = h/2, the cart being the two
    rolling discs of effective mass m_c = 2 (M_W + J_w/R^2) = 3 M_W, pushed by
    F = f_dl + f_dr. The standard closed forms (theta from upright, forward positive):
      x_ddot     = (F + m sin(th) (l th_dot^2 - g cos(th))) / (m_c + m sin^2(th))
      theta_ddot = ((m_c + m) g sin(th) - cos(th) (F + m l th_dot^2 sin(th)))
                   / (l (m_c + m sin^2(th)))
    """
    limit = {S.M_R: 0, S.J_v: 0, S.K_m: 0, S.K_f: 0, S.f_dp: 0, S.alpha_slope: 0}
    m, l, m_c, F = S.M_V, S.h / 2, 3 * S.M_W, S.f_dl + S.f_dr
    s, c, w = sp.sin(S.theta_p), sp.cos(S.theta_p), S.theta_p_dot
    x_dd = (F + m * s * (l * w**2 - S.g * c)) / (m_c + m * s**2)
    th_dd = ((m_c + m) * S.g * s - c * (F + m * l * w**2 * s)) / (l * (m_c + m * s**2))
    for back_emf in La.BACK_EMF:
        f = La.state_derivative(back_emf)
        for ours, textbook in ((f[1], th_dd), (f[3], x_dd)):
            diff = sp.cancel(sp.together(ours.subs(limit) - textbook).subs(c**2, 1 - s**2))
            assert diff == 0


def test_cart_pole_on_an_incline_is_exact():
    """The same limit on a slope alpha (x along it, theta from its normal): from
    T = (m_c + m) x'^2/2 + m l cos(th) x' th' + m l^2 th'^2/2 and
    V = (2 M_W + m) g x sin(a) + m g l cos(th - a) (gravity pulls on the wheels' mass, not
    on the rolling inertia in m_c), by hand:
      x_ddot     = (F - (2 M_W + m) g sin(a) + m (l th'^2 sin(th) - g cos(th) sin(th - a)))
                   / (m_c + m sin^2(th))
      theta_ddot = (g sin(th - a) - cos(th) x_ddot) / l
    """
    limit = {S.M_R: 0, S.J_v: 0, S.K_m: 0, S.K_f: 0, S.f_dp: 0}
    m, l, m_c, F, a = S.M_V, S.h / 2, 3 * S.M_W, S.f_dl + S.f_dr, S.alpha_slope
    s, c, w = sp.sin(S.theta_p), sp.cos(S.theta_p), S.theta_p_dot
    x_dd = (F - (2 * S.M_W + m) * S.g * sp.sin(a) + m * (l * w**2 * s - S.g * c
                                                    * sp.sin(S.theta_p - a))) / (m_c + m * s**2)
    th_dd = (S.g * sp.sin(S.theta_p - a) - c * x_dd) / l
    for back_emf in La.BACK_EMF:
        f = La.state_derivative(back_emf)
        for ours, textbook in ((f[1], th_dd), (f[3], x_dd)):
            assert is_zero(sp.expand_trig(ours.subs(limit) - textbook))


def test_cart_pole_check_is_sharp():
    # The same comparison catches a wrong cart mass (2 M_W: wheel spin forgotten).
    limit = {S.M_R: 0, S.J_v: 0, S.K_m: 0, S.K_f: 0, S.f_dp: 0, S.alpha_slope: 0}
    m, l, s, c = S.M_V, S.h / 2, sp.sin(S.theta_p), sp.cos(S.theta_p)
    wrong = (S.f_dl + S.f_dr + m * s * (l * S.theta_p_dot**2 - S.g * c)) / (2 * S.M_W + m * s**2)
    diff = sp.cancel(sp.together(La.state_derivative()[3].subs(limit) - wrong))
    assert diff.subs(c**2, 1 - s**2) != 0


@pytest.mark.parametrize("back_emf", La.BACK_EMF)
def test_differential_drive_yaw_at_zero_heading(back_emf):
    """At delta = 0 the yaw row is the textbook differential drive: the body's J_delta
    plus the wheels' effective masses (M_W + J_w/R^2) at lever D/2, driven by the wheel
    forces C/R and f_d at the same lever:
      (J_delta + 2 (3 M_W/2)(D/2)^2) delta_ddot = (D/2)((C_L - C_R)/R + f_dl - f_dr),
    with C_L - C_R = K_m v_delta / r - (K_m K_e / r + K_f) D delta_dot / R
    (the chassis' pitch rate cancels in the difference for either back-EMF choice)."""
    b = S.K_m * S.K_e / S.r + S.K_f
    c_diff = S.K_m * S.v_delta / S.r - b * S.D * S.delta_dot / S.R
    inertia = (S.M_R + S.M_V) * S.D**2 / 12 + 3 * S.M_W * S.D**2 / 4
    textbook = S.D / 2 * (c_diff / S.R + S.f_dl - S.f_dr) / inertia
    ours = La.state_derivative(back_emf)[5].subs(S.delta, 0)
    assert sp.cancel(ours - textbook) == 0


def _energy_rate_terms(back_emf: str, inputs: bool = False):
    """grad(E) . x_dot term by term, a numeric function of (state, params[, u, d]);
    without ``inputs`` the voltages and disturbances are zero."""
    E = La.mechanical_energy()
    f = La.state_derivative(back_emf)
    f = f if inputs else [fi.subs(NO_INPUT) for fi in f]
    terms = [sp.diff(E, x) * fi for x, fi in zip(S.STATE, f, strict=True)]
    args = S.STATE + S.PARAMS + (S.INPUT + S.DISTURBANCE if inputs else ())
    return sp.lambdify(args, terms, "numpy")


def _random_states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        a = rng.uniform(-1.2, 1.2, 2)
        rates = rng.uniform(-5, 5, 3)
        state = [a[0], rates[0], rng.uniform(-5, 5), rates[1], a[1], rates[2]]
        p = dict(S.NOMINAL, M_R=rng.uniform(0, 250), L_r=rng.uniform(0, 3),
                 K_f=rng.uniform(0, 0.05))
        yield state, [p[s.name] for s in S.PARAMS], p


def test_passive_with_relative_back_emf():
    """Back-EMF and friction on the wheel-chassis relative speed only dissipate:
    dE/dt = -(K_m K_e/r + K_f) sum (theta_W_dot - theta_p_dot)^2 <= 0 with u = d = 0."""
    rate = _energy_rate_terms("relative")
    rates = []
    for state, params, _ in _random_states(500, seed=1):
        terms = np.array(rate(*state, *params), dtype=float)
        scale = np.abs(terms).sum()
        assert terms.sum() <= 1e-9 * scale
        rates.append(terms.sum() / scale)
    assert min(rates) < -1e-3  # damping is present


def test_absolute_back_emf_is_not_passive_but_bounded():
    """The paper's EMF (Eq 29) uses the absolute wheel speed omega, while the motor's
    power goes into the relative motion: dE/dt = -b sum omega_i (omega_i - theta_p_dot),
    b = K_m K_e/r + K_f, which is positive when the chassis pitches faster than the
    wheels turn; its maximum over the wheel speeds is b theta_p_dot^2 / 2."""
    rate = _energy_rate_terms("absolute")
    positive = 0
    for state, params, p in _random_states(500, seed=2):
        terms = np.array(rate(*state, *params), dtype=float)
        b = p["K_m"] * p["K_e"] / p["r"] + p["K_f"]
        bound = b * state[1] ** 2 / 2
        assert terms.sum() <= bound + 1e-9 * (np.abs(terms).sum() + bound)
        positive += terms.sum() > 1e-9 * np.abs(terms).sum()
    # The bound is attained with the wheels at half the pitch rate, both EMF options:
    th_dot = 2.0
    state = [0.3, th_dot, 0.0, S.NOMINAL["R"] * th_dot / 2, 0.0, 0.0]
    params = [S.NOMINAL[s.name] for s in S.PARAMS]
    b = S.NOMINAL["K_m"] * S.NOMINAL["K_e"] / S.NOMINAL["r"] + S.NOMINAL["K_f"]
    assert sum(rate(*state, *params)) == pytest.approx(b * th_dot**2 / 2, rel=1e-12)
    relative = _energy_rate_terms("relative")
    assert sum(relative(*state, *params)) == pytest.approx(-b * th_dot**2 / 2, rel=1e-12)
    assert positive > 0


@pytest.mark.parametrize("back_emf", La.BACK_EMF)
def test_power_balance_with_inputs_and_disturbances(back_emf):
    """dE/dt equals the power of the motor couples plus that of the disturbances, at
    seeded states with random voltages and forces (1e-12 relative)."""
    rate = _energy_rate_terms(back_emf, inputs=True)
    th, th_d, x_d, de, de_d = S.theta_p, S.theta_p_dot, S.x_wm_dot, S.delta, S.delta_dot
    spread = S.D * de_d / (2 * sp.cos(de) ** 2)  # d/dt of D tan(delta)/2 (Eq 21)
    L = (S.M_V * S.h / 2 + S.M_R * S.c_R * S.L_r) / (S.M_R + S.M_V)  # Eq 27
    power = S.f_dp * (x_d + L * sp.cos(th) * th_d)
    for side, v, f_d in ((1, (S.v_theta + S.v_delta) / 2, S.f_dl),
                         (-1, (S.v_theta - S.v_delta) / 2, S.f_dr)):
        wheel = (x_d + side * spread) / S.R
        omega = wheel - th_d if back_emf == "relative" else wheel
        torque = S.K_m * (v - S.K_e * omega) / S.r - S.K_f * omega
        power += torque * (wheel - th_d) + f_d * S.R * wheel
    power_fn = sp.lambdify(S.STATE + S.PARAMS + S.INPUT + S.DISTURBANCE, power, "numpy")
    rng = np.random.default_rng(3)
    for state, params, _ in _random_states(100, seed=4):
        inputs = list(rng.uniform(-20, 20, 2)) + list(rng.uniform(-50, 50, 3))
        terms = np.array(rate(*state, *params, *inputs), dtype=float)
        expected = power_fn(*state, *params, *inputs)
        assert terms.sum() == pytest.approx(expected, rel=1e-12, abs=1e-12 * np.abs(terms).sum())


@pytest.mark.parametrize("row,col", [(0, 2), (2, 0), (1, 2), (2, 1)])
def test_solve_refuses_a_yaw_row_coupled_to_pitch_or_translation(row, col):
    """The explicit solve relies on the yaw row decoupling (it does for this robot: the
    mass matrix is block diagonal); a coupled one is refused, not solved wrongly."""
    a, b, c = sp.symbols("a b c", positive=True)
    mass = sp.diag(a, b, c)
    mass[row, col] = 1
    with pytest.raises(ValueError, match="^expected yaw to decouple from pitch/translation$"):
        La._solve(mass, sp.Matrix([1, 2, 3]))
    th, x, yaw = La._solve(sp.diag(a, b, c), sp.Matrix([1, 2, 3]))
    assert (th, x, yaw) == (1 / a, 2 / b, 3 / c)
