"""The generated EKF steps against independent NumPy / mpmath computations.

The update is the Joseph form. In exact arithmetic it equals the simple form (I - KH) P,
so the difference only shows in floating point, on an ill-conditioned case: the project's
own setting (parameter variances of hundreds, state variances of 1e-8, measurement
variance 1e-14) makes the posterior state covariance ~1e-14 out of entries ~1e2, and the
simple form loses it to cancellation. The exact posterior is computed with 50 digits.
"""

import mpmath
import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.scenario import load_case

NX, NXA = 6, 8
H = np.hstack([np.eye(NX), np.zeros((NX, NXA - NX))])


def _ill_conditioned(seed: int = 0):
    """P_pred = F P0 F^T + Q with the defaults' P0, Q, R and a made-up one-step coupling F
    of states and parameters; the prediction xa_pred at the nominal rider."""
    ekf = load_case(1).ekf
    rng = np.random.default_rng(seed)
    F = np.eye(NXA) + 1e-3 * rng.normal(size=(NXA, NXA))
    F[NX:, :] = np.eye(NXA)[NX:]  # random-walk parameters
    P = F @ ekf.P0 @ F.T + ekf.Q
    xa = np.r_[rng.normal(0, 1e-3, NX), 80.0, 1.8]
    return xa, (P + P.T) / 2, ekf.R


def _exact_posterior(P: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(I - K H) P with K = P H^T (H P H^T + R)^-1, in 50-digit arithmetic."""
    mpmath.mp.dps = 50
    Pm, Rm, Hm = (mpmath.matrix(a.tolist()) for a in (P, R, H))
    K = Pm * Hm.T * (Hm * Pm * Hm.T + Rm) ** -1
    return np.array(((mpmath.eye(NXA) - K * Hm) * Pm).tolist(), dtype=float)


def _numpy_forms(P: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Joseph, simple) in float64, written out independently of the generated code."""
    K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
    I_KH = np.eye(NXA) - K @ H
    return I_KH @ P @ I_KH.T + K @ R @ K.T, I_KH @ P


def _state_block_error(A: np.ndarray, exact: np.ndarray) -> float:
    return float(np.abs(A - exact)[:NX, :NX].max() / np.abs(exact[:NX, :NX]).max())


def _update(kind: str, xa, P, y, R):
    """The generated update the rollout runs: batch (any R) or channel by channel (the
    rollout's choice for a diagonal R, which it then passes as its diagonal)."""
    if kind == "diagonal":
        return g.ekf_update_diagonal(xa, P, y, np.diag(R))
    return g.ekf_update(xa, P, y, R)


UPDATES = ("batch", "diagonal")


@pytest.mark.parametrize("kind", UPDATES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_update_is_the_joseph_form_not_the_simple_one(seed, kind):
    xa, P, R = _ill_conditioned(seed)
    exact = _exact_posterior(P, R)
    joseph, simple = _numpy_forms(P, R)
    _, P_gen, _ = _update(kind, xa, P, xa[:NX], R)
    err_gen, err_joseph = _state_block_error(P_gen, exact), _state_block_error(joseph, exact)
    err_simple = _state_block_error(simple, exact)
    assert err_joseph < 1e-13  # the Joseph form keeps the small posterior ...
    assert err_simple > 1e-7  # ... the simple form loses it: the difference is measurable
    assert err_gen < 1e-13 and err_gen < 1e-3 * err_simple
    assert _state_block_error(P_gen, joseph) < 1e-13


def test_update_equals_its_formulas_on_a_well_conditioned_case():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(NXA, NXA))
    P = A @ A.T + np.eye(NXA)
    B = rng.normal(size=(NX, NX))
    R = B @ B.T + 0.5 * np.eye(NX)
    xa, y = np.r_[rng.normal(size=NX), 90.0, 2.0], rng.normal(size=NX)
    xa_new, P_new, innovation = g.ekf_update(xa, P, y, R)
    K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
    joseph, _ = _numpy_forms(P, R)
    np.testing.assert_allclose(innovation, y - xa[:NX], rtol=1e-15)
    np.testing.assert_allclose(xa_new, xa + K @ (y - xa[:NX]), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P_new, joseph, rtol=1e-10, atol=1e-12)


def test_diagonal_update_equals_the_batch_update():
    """The two generated updates on the same diagonal R (random covariances, well
    conditioned: R of the size of P's diagonal): the same posterior to 1e-13 of each
    entry's scale (sqrt(P_aa P_bb), |xa_a| + sqrt(P_aa); rounding: measured 6e-15 and
    9e-16), the same innovation."""
    rng = np.random.default_rng(6)
    for _ in range(50):
        A = rng.normal(size=(NXA, NXA)) * 10.0 ** rng.uniform(-4, 1, NXA)
        P = A @ A.T + np.diag(10.0 ** rng.uniform(-8, 0, NXA))
        R = np.diag(np.diag(P)[:NX] * 10.0 ** rng.uniform(-2, 1, NX))
        xa, y = np.r_[rng.normal(size=NX), 90.0, 2.0], rng.normal(size=NX)
        xb, Pb, ib = _update("batch", xa, P, y, R)
        xd, Pd, i_d = _update("diagonal", xa, P, y, R)
        d = np.sqrt(np.diag(P))
        assert (np.abs(xd - xb) / (np.abs(xa) + d)).max() <= 1e-13
        assert (np.abs(Pd - Pb) / np.outer(d, d)).max() <= 1e-13
        np.testing.assert_array_equal(i_d, ib)
        np.testing.assert_array_equal(Pd, Pd.T)


@pytest.mark.parametrize("kind", UPDATES)
def test_update_projects_the_rider_onto_physical_values(kind):
    """An innovation that drives M_R and L_r below zero: they stop at 0, the states not."""
    rng = np.random.default_rng(5)
    P = np.eye(NXA)
    P[1, 6] = P[6, 1] = 0.9  # theta_p_dot correlated with M_R ...
    P[3, 7] = P[7, 3] = -0.9  # ... x_wm_dot anti-correlated with L_r
    R = np.eye(NX)
    xa = np.r_[np.zeros(NX), 0.5, 0.2]
    y = np.zeros(NX)
    y[1], y[3] = -5.0, 5.0
    xa_new, _, _ = _update(kind, xa, P, y, R)
    K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
    unprojected = xa + K @ y
    assert (unprojected[NX:] < 0).all()
    np.testing.assert_allclose(xa_new[:NX], unprojected[:NX], rtol=1e-12, atol=1e-15)
    assert (xa_new[NX:] == 0).all()
    y[1], y[3] = 0.1, -0.1  # a small innovation: no projection
    xa_new, _, _ = _update(kind, xa, P, y, R)
    np.testing.assert_allclose(xa_new, xa + K @ y, rtol=1e-12)
    del rng


def _augmented_step(xa, u, p, dt):
    """xa -> (rk4_step of the plant with (M_R, L_r) from xa, d = 0; the parameters)."""
    p = p.copy()
    p[list(g.ESTIMATED_INDEX)] = xa[NX:]
    return np.r_[g.rk4_step(xa[:NX], u, p, np.zeros(3), dt), xa[NX:]]


@pytest.mark.parametrize("seed", [0, 1])
def test_prediction_is_the_rk4_map_and_its_jacobian(seed):
    """xa_pred = RK4 map of the augmented model; P_pred = F P F^T + Q with F from central
    differences of that map (the generated F is CasADi's AD of it)."""
    rng = np.random.default_rng(seed)
    xa = np.r_[rng.uniform(-0.3, 0.3, NX), rng.uniform(0, 250), rng.uniform(0, 3)]
    u, dt = rng.uniform(-10, 10, 2), 1e-2
    A = rng.normal(size=(NXA, NXA))
    P, Q = A @ A.T + np.eye(NXA), np.diag(rng.uniform(0, 1e-3, NXA))
    xa_pred, P_pred = g.ekf_predict(xa, P, u, g.NOMINAL, Q, dt)
    np.testing.assert_array_equal(xa_pred, _augmented_step(xa, u, g.NOMINAL, dt))
    F = np.empty((NXA, NXA))
    for j in range(NXA):
        h = 1e-6 * max(1.0, abs(xa[j]))
        e = np.zeros(NXA)
        e[j] = h
        F[:, j] = (_augmented_step(xa + e, u, g.NOMINAL, dt)
                   - _augmented_step(xa - e, u, g.NOMINAL, dt)) / (2 * h)
    np.testing.assert_allclose(P_pred, F @ P @ F.T + Q, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(P_pred, P_pred.T)
