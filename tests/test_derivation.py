"""The derivation against the paper (Eqs 32-70), decided exactly and cross-checked numerically.

Reference: "Modelling and robust controller design for an underactuated self-balancing
robot with uncertain parameter estimation", PLOS ONE (doi 10.1371/journal.pone.0285495).
"""

import dataclasses

import numpy as np
import pytest
import sympy as sp

from sbr_codegen.derivation import check, newton, printed, smc
from sbr_codegen.derivation import symbols as S

CLOSED_FORMS = ["A", "B1", "C1", "B2", "C2", "D_theta", "D_x", "A3", "B3", "M3", "D_delta",
                "M1", "M2", "D1", "E1", "D3", "E3", "theta_p_ddot", "x_wm_ddot", "delta_ddot",
                "v_theta", "v_delta", "v_l", "v_r"]


@pytest.mark.parametrize("name", CLOSED_FORMS)
def test_closed_form_matches_exactly(diff_results, name):
    assert diff_results[name].status == "match"
    assert diff_results[name].difference == 0


@pytest.mark.parametrize("name", ["eq32", "eq42"])
def test_known_misprints_are_found(diff_results, name):
    r = diff_results[name]
    assert r.status == "misprint"
    assert not check.is_zero(r.difference)


def test_misprint_status_does_not_come_from_the_errata_list():
    # With no documented errata, the same items are still classified as misprints,
    # but the verdict fails because they are undocumented.
    results = check.compare(errata={})
    assert {r.name for r in results if r.status == "misprint"} == {"eq32", "eq42"}
    assert check.verdict(results, errata={}) == 1


def test_corrupted_printed_form_is_reported_as_differs():
    bad_b1 = printed.B1 + sp.sin(S.theta_p) ** 3 * printed.M  # a wrong extra term
    corrupted = tuple(dataclasses.replace(p, expr=bad_b1) if p.name == "B1" else p
                      for p in printed.ITEMS)
    results = {r.name: r for r in check.compare(corrupted)}
    assert results["B1"].status == "differs"
    assert check.verdict(list(results.values())) == 1


def test_exact_zero_test_is_sharp():
    s, c = sp.sin(S.theta_p), sp.cos(S.theta_p)
    assert check.is_zero((s**2 + c**2) ** 3 - 1)
    assert check.is_zero(sp.tan(S.delta) ** 2 + 1 - sp.sec(S.delta) ** 2)
    assert not check.is_zero((s**2 + c**2) ** 3 - 1 + sp.Rational(1, 10**12) * s)
    assert not check.is_zero(newton.L - S.h / 2)  # L is only h/2 without a rider


def _random_points(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    pts = []
    for _ in range(n):
        p = {c.symbol: c.nominal * rng.uniform(0.5, 1.5) for c in S.TABLE}
        p[S.M_R] = rng.uniform(0.0, 250.0)
        p[S.L_r] = rng.uniform(0.0, 3.0)
        p[S.K_f] = 0.0
        for sym in S.STATE:
            p[sym] = rng.uniform(-1.2, 1.2) if sym in (S.theta_p, S.delta) else rng.uniform(-5, 5)
        for sym in S.INPUT + S.DISTURBANCE:
            p[sym] = rng.uniform(-20, 20)
        pts.append(p)
    return pts


@pytest.mark.parametrize("name", ["theta_p_ddot", "x_wm_ddot", "delta_ddot"])
def test_derived_accelerations_equal_printed_numerically(name):
    """100 seeded random physical points, Eqs 52, 53, 58: relative error <= 1e-12."""
    args = S.PARAMS + S.STATE + S.INPUT + S.DISTURBANCE
    derived = newton.expand_aux(newton.derive()[name])
    printed_ = newton.expand_aux(printed.BY_NAME[name].expr)
    f_der = sp.lambdify(args, derived, "mpmath")
    f_pri = sp.lambdify(args, printed_, "mpmath")
    import mpmath

    mpmath.mp.dps = 30
    for p in _random_points(100, seed=2023):
        vals = [mpmath.mpf(p[a]) for a in args]
        a, b = f_der(*vals), f_pri(*vals)
        assert abs(a - b) <= 1e-12 * max(abs(a), abs(b), 1e-300)


def test_smc_law_enforces_reaching_law_exactly():
    """Eqs 63-64: the derived v_theta, v_delta in the derived dynamics give S_dot = -K tanh S."""
    dyn = newton.derive()
    law = smc.derive_smc()
    th_dd = dyn["theta_p_ddot"].subs(smc.NO_DISTURBANCE).subs(S.v_theta, law["v_theta"])
    de_dd = dyn["delta_ddot"].subs(smc.NO_DISTURBANCE).subs(S.v_delta, law["v_delta"])
    s_dot_th = smc.sliding_rate(th_dd, S.theta_d_ddot, S.a_theta, smc.theta_e_dot)
    s_dot_de = smc.sliding_rate(de_dd, S.delta_d_ddot, S.a_delta, smc.delta_e_dot)
    assert check.is_zero(s_dot_th + S.K_theta * sp.tanh(smc.S_theta))
    assert check.is_zero(s_dot_de + S.K_delta * sp.tanh(smc.S_delta))
    # ... and it is a real statement: a wrong gain breaks it.
    assert not check.is_zero(s_dot_th + 2 * S.K_theta * sp.tanh(smc.S_theta))


def test_no_paper_number_is_baked_into_the_model():
    """Only small exact rationals (the structure of the equations) appear in the model."""
    for expr in newton.state_derivative():
        for num in expr.atoms(sp.Number):
            assert num.is_Rational and abs(num.q) <= 12 and abs(num.p) <= 36, num


def test_parameter_table_is_complete_and_named_once():
    assert len({c.name for c in S.TABLE}) == len(S.TABLE)
    assert S.NOMINAL["J_v"] == 1.49 and S.NOMINAL["M_R"] == 80.0 and S.NOMINAL["L_r"] == 1.8
    free = set().union(*(e.free_symbols for e in newton.state_derivative()))
    assert free <= set(S.PARAMS + S.STATE + S.INPUT + S.DISTURBANCE)


def test_errata_file_documents_every_known_misprint():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "ERRATA.md").read_text()
    for name in printed.DOCUMENTED_ERRATA:
        assert f"Eq {name.removeprefix('eq')}" in text
