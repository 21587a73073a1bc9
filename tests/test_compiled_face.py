"""The NumPy face of the compiled library (``runtime/compiled.py``): what it accepts (lists,
integers, column vectors, matrices in either memory order) and how it refuses the rest."""

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from tests.test_ekf import _augmented_step

X = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])


def test_lists_integers_and_column_vectors_are_the_same_call():
    want = g.dynamics(X, [1.0, -2.0], g.NOMINAL, [0.0, 3.0, 0.0])
    np.testing.assert_array_equal(g.dynamics(list(X), [1, -2], list(g.NOMINAL), [0, 3, 0]),
                                  want)
    np.testing.assert_array_equal(
        g.dynamics(X.reshape(6, 1), np.array([[1.0], [-2.0]]), g.NOMINAL.reshape(-1, 1),
                   np.array([0, 3, 0]).reshape(3, 1)), want)
    assert g.rk4_step(X, [1, -2], g.NOMINAL, [0, 3, 0], 1) == pytest.approx(
        g.rk4_step(X, [1.0, -2.0], g.NOMINAL, [0.0, 3.0, 0.0], 1.0), rel=1e-15)


def test_matrix_arguments_are_read_in_their_own_layout():
    """A non-symmetric P, in C or in Fortran order: P_pred is F P F^T + Q for that P (F
    from central differences of the RK4 map; the generated code keeps the upper triangle),
    so reading P transposed would show."""
    rng = np.random.default_rng(2)
    xa, u, dt = np.r_[X, 90.0, 2.0], np.array([1.0, 0.0]), 1e-2
    P = rng.normal(size=(8, 8)) + 3 * np.eye(8)  # not symmetric
    Q = np.diag(rng.uniform(0, 1e-3, 8))
    F = np.empty((8, 8))
    for j in range(8):
        e = np.zeros(8)
        e[j] = h = 1e-6 * max(1.0, abs(xa[j]))
        F[:, j] = (_augmented_step(xa + e, u, g.NOMINAL, dt)
                   - _augmented_step(xa - e, u, g.NOMINAL, dt)) / (2 * h)
    want = np.triu(F @ P @ F.T + Q)
    for layout in (np.ascontiguousarray, np.asfortranarray):
        _, P_pred = g.ekf_predict(xa, layout(P), u, g.NOMINAL, Q, dt)
        np.testing.assert_allclose(np.triu(P_pred), want, rtol=1e-6, atol=1e-8)


def test_refusals_name_the_function_and_the_argument():
    with pytest.raises(ValueError, match=r"^dynamics: argument 'u' has shape \(3,\), "
                                         r"expected \(2,\) or \(N, 2\) for N points$"):
        g.dynamics(X, np.zeros(3), g.NOMINAL, np.zeros(3))
    with pytest.raises(ValueError, match=r"^ekf_update: argument 'R_meas' has shape \(6,\), "
                                         r"expected \(6, 6\) or \(N, 6, 6\) for N points$"):
        g.ekf_update(np.zeros(8), np.eye(8), X, np.zeros(6))
    with pytest.raises(TypeError, match=r"^dynamics\(\) takes 4 arguments \(x, u, p, d\), "
                                        r"got 3$"):
        g.dynamics(X, np.zeros(2), g.NOMINAL)
    with pytest.raises(ValueError, match=r"^unknown model 'newton'; known: lagrangian, "
                                         r"lagrangian_relative, paper, paper_inductance$"):
        g.model("newton")
