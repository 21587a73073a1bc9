"""``runtime/lqr.py`` on known answers: the LQR gain of problems solved by hand, Bryson's
rule, the Newton-Kleinman iteration against the closed form, a small ELQR gain table
(nodes exact, uniform in the square roots, bilinear between them) and the one-line
refusal when the [lqr] settings admit no design."""

import math

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import lqr
from sbr_codegen.runtime.scenario import ScenarioError, load_case


def _scalar_gain(a: float, b: float, q: float, r: float) -> float:
    """x' = a x + b u, cost q x^2 + r u^2: the CARE 2 a X - b^2 X^2 / r + q = 0 has the
    stabilising root X = r (a + sqrt(a^2 + b^2 q / r)) / b^2, so K = b X / r."""
    return (a + math.sqrt(a * a + b * b * q / r)) / b


def test_gain_of_problems_solved_by_hand():
    """(python-control's gain agrees with SciPy's: tests/test_controllers.py.)"""
    K = lqr.lqr_gain(np.array([[2.0]]), np.array([[0.5]]), np.array([[3.0]]), np.array([[4.0]]))
    np.testing.assert_allclose(K, [[_scalar_gain(2.0, 0.5, 3.0, 4.0)]], rtol=1e-12)
    # the double integrator x'' = u with Q = I, R = 1: K = [1, sqrt(3)]
    K = lqr.lqr_gain(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2),
                     np.eye(1))
    np.testing.assert_allclose(K, [[1.0, math.sqrt(3.0)]], rtol=1e-12)


@pytest.mark.filterwarnings("ignore")
def test_python_control_backend_solves_the_same_problem():
    pytest.importorskip("control")
    K = lqr.lqr_gain(np.array([[2.0]]), np.array([[0.5]]), np.array([[3.0]]), np.array([[4.0]]),
                     backend="control")
    assert type(K) is np.ndarray and K.shape == (1, 1)
    np.testing.assert_allclose(K, [[_scalar_gain(2.0, 0.5, 3.0, 4.0)]], rtol=1e-12)


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError) as err:
        lqr.lqr_gain(np.eye(1), np.eye(1), np.eye(1), np.eye(1), backend="slycot")
    assert str(err.value) == "unknown LQR backend 'slycot'; expected scipy or control"


def test_brysons_rule_weights_every_state_and_input():
    sc = load_case(1).with_changes(max_theta_p=0.2, max_delta_dot=4.0, max_v_theta=2.0,
                                   max_v_delta=0.5)
    Q, R = lqr.weights(sc)
    np.testing.assert_allclose([Q[0, 0], Q[5, 5], R[0, 0], R[1, 1]], [25.0, 1 / 16, 0.25, 4.0],
                               rtol=1e-15)
    assert np.count_nonzero(Q - np.diag(np.diag(Q))) == 0 and R[0, 1] == R[1, 0] == 0


def test_newton_kleinman_from_a_neighbours_gain_converges_to_the_riccati_solution():
    """Two riders at once, each started from the nominal rider's gain (which stabilises
    both), against SciPy's Schur-method solution of the same equation."""
    Q, R = lqr.weights(load_case(1))
    AB = [lqr.linearize(g.params(M_R=m, L_r=l)) for m, l in ((100.0, 2.0), (20.0, 0.5))]
    A, B = (np.array(x) for x in zip(*AB, strict=True))
    start = lqr.lqr_gain(*lqr.linearize(g.NOMINAL), Q, R)
    for a, b in AB:
        assert np.linalg.eigvals(a - b @ start).real.max() < 0
    K = lqr._newton_kleinman(A, B, np.array([start, start]), Q, R)
    for k, (a, b) in zip(K, AB, strict=True):
        exact = lqr.lqr_gain(a, b, Q, R)
        np.testing.assert_allclose(k, exact, rtol=0, atol=1e-10 * np.abs(exact).max())
        assert np.abs(k - start).max() > 1e-3 * np.abs(exact).max()  # it did move


#: A 3 x 3 table up to 100 kg and 4 m: nodes at 0, 25, 100 kg and 0, 1, 4 m.
SMALL = dict(schedule_n_M_R=3, schedule_n_L_r=3, schedule_M_R_max=100.0, schedule_L_r_max=4.0)


def test_a_small_gain_table_is_exact_at_its_nodes_and_bilinear_in_the_square_roots():
    sc = load_case(1).with_changes(**SMALL)
    tab = lqr.schedule(sc)
    np.testing.assert_array_equal(tab.M_R, [0.0, 25.0, 100.0])
    np.testing.assert_array_equal(tab.L_r, [0.0, 1.0, 4.0])
    assert (tab.c.n_M_R, tab.c.n_L_r, tab.c.n_gains) == (3, 3, 12)
    assert (tab.c.sqrt_M_R_max, tab.c.sqrt_L_r_max) == (10.0, 2.0)
    Q, R = lqr.weights(sc)
    for i, m in enumerate(tab.M_R):
        for j, l in enumerate(tab.L_r):
            K = lqr.lqr_gain(*lqr.linearize(g.params(M_R=m, L_r=l)), Q, R).ravel()
            np.testing.assert_allclose(tab.gains[i, j], K, rtol=0, atol=1e-10 * np.abs(K).max())
            np.testing.assert_array_equal(lqr.interpolated(tab, m, l), tab.gains[i, j])
    # the centre of the cell [25, 100] kg x [1, 4] m in the square roots (7.5^2, 1.5^2):
    # the mean of its four corners
    corners = tab.gains[1:, 1:].reshape(4, 12).mean(axis=0)
    np.testing.assert_allclose(lqr.interpolated(tab, 56.25, 2.25), corners, rtol=1e-12)


def test_the_nominal_gain_is_the_design_at_the_nominal_rider_and_a_copy():
    sc = load_case(1)
    K = lqr.nominal_gain(sc)
    np.testing.assert_array_equal(
        K, lqr.lqr_gain(*lqr.linearize(g.NOMINAL), *lqr.weights(sc)).ravel())
    K[:] = 0.0  # the caller's copy: the cached design is unchanged
    np.testing.assert_array_equal(
        lqr.nominal_gain(sc), lqr.lqr_gain(*lqr.linearize(g.NOMINAL), *lqr.weights(sc)).ravel())


@pytest.mark.parametrize("changes,why", [
    ({"max_theta_p": 1e-150}, "(LinAlgError: "),      # Q entry 1e300: no finite solution
    ({"max_v_theta": 1e150}, "(ValueError: "),        # R entry 1e-300: singular
])
@pytest.mark.filterwarnings("ignore")
def test_settings_that_admit_no_design_are_one_line_refusals(changes, why):
    sc = load_case(1).with_changes(**changes)
    for design in (lqr.nominal_gain, lqr.schedule):
        with pytest.raises(ScenarioError) as err:
            design(sc)
        msg = str(err.value)
        assert msg.startswith(f"case1.toml: the [lqr] settings give no LQR design {why}")
        assert msg.endswith("); expected other weights or schedule maxima") and "\n" not in msg


def test_a_gain_table_that_does_not_converge_is_a_one_line_refusal(monkeypatch):
    """One Newton-Kleinman step cannot reach the tolerance from a neighbour's gain."""
    monkeypatch.setattr(lqr, "NK_MAX_STEPS", 1)
    sc = load_case(1).with_changes(**{**SMALL, "schedule_M_R_max": 50.0})  # not cached yet
    with pytest.raises(ScenarioError) as err:
        lqr.schedule(sc)
    assert str(err.value) == (
        "case1.toml: the [lqr] settings give no LQR design (RuntimeError: Newton-Kleinman did "
        "not converge for the ELQR gain table); expected other weights or schedule maxima")
