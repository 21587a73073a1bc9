"""``derivation/variants.py``'s energy of the paper's model on its own: with the motors
inert (no back-EMF, no friction, no voltage) and no disturbance, the energy it states is
conserved along the paper's Eqs 52, 53, 58 exactly (the audit checks the same along runs)."""

import mpmath
import numpy as np
import pytest
import sympy as sp

from sbr_codegen.derivation import newton, variants
from sbr_codegen.derivation import symbols as S

#: the motors inert, no disturbance, the paper's flat floor: the model is conservative
INERT = {S.K_e: 0, S.K_f: 0, S.v_theta: 0, S.v_delta: 0, S.f_dp: 0, S.f_dl: 0, S.f_dr: 0,
         S.alpha_slope: 0}


@pytest.mark.parametrize("naive_yaw", [False, True])
def test_the_paper_energy_is_conserved_by_the_papers_equations(naive_yaw):
    """dE/dt = grad E . x_dot at random states, in 40 digits: 0 to 1e-25 of the size of
    its terms for the pitch and travel (any wrong mass or coupling leaves O(1)); the yaw
    part of ``naive_yaw`` (1/2 I_58 delta'^2, not Eq 58's integral) is not conserved."""
    nominal = {c.symbol: sp.Rational(str(c.nominal)) for c in S.TABLE}  # exact constants
    E = variants.paper_energy(naive_yaw).subs(INERT).subs(nominal)
    f = [e.subs(INERT).subs(nominal) for e in newton.state_derivative()]
    terms = [sp.diff(E, x) * fx for x, fx in zip(S.STATE, f, strict=True)]
    rate = sp.lambdify(S.STATE, terms, "mpmath")
    rng = np.random.default_rng(11)
    worst_pitch = worst_yaw = mpmath.mpf(0)
    with mpmath.workdps(40):
        for _ in range(6):
            x = [mpmath.mpf(float(v)) for v in rng.uniform(-0.8, 0.8, 6)]
            t = rate(*x)
            pitch = abs(sum(t[:4])) / max(abs(v) for v in t[:4])
            yaw = abs(sum(t[4:])) / max(max(abs(v) for v in t[4:]), mpmath.mpf(1e-30))
            worst_pitch, worst_yaw = max(worst_pitch, pitch), max(worst_yaw, yaw)
    assert worst_pitch < 1e-25, worst_pitch
    assert (worst_yaw > 1e-3) if naive_yaw else (worst_yaw < 1e-25), worst_yaw


def test_the_yaw_energy_is_the_kinetic_energy_at_zero_heading():
    """Eq 58's integral 1/2 I_58^2 / I_58(0) delta'^2 and the naive 1/2 I_58 delta'^2 agree
    where I_58 = I_58(0) (delta = 0): an energy in joules, not scaled by I_58(0)^2; and
    they differ elsewhere."""
    exact, naive = variants.paper_energy(False), variants.paper_energy(True)
    assert sp.simplify((exact - naive).subs(S.delta, 0)) == 0
    assert sp.simplify((exact - naive).subs(S.delta, sp.Rational(1, 3))) != 0


def test_the_paper_energy_has_the_lagrangian_models_travel_and_yaw_inertia():
    """Its Hessian in the rates against the independent Lagrangian model's: the same
    travel mass, and at delta = 0 the same yaw inertia (J_delta and the wheels at D/2; the
    pitch inertia is where the two models differ, derivation/lagrange.py)."""
    from sbr_codegen.derivation import lagrange

    rates = S.STATE[1::2]
    paper, other = variants.paper_energy(), lagrange.mechanical_energy()
    for k in (1, 2):
        diff = sp.diff(paper, rates[k], 2) - sp.diff(other, rates[k], 2)
        assert sp.simplify(diff.subs(S.delta, 0)) == 0, S.STATE[2 * k + 1]
