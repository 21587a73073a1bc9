"""What ``help()`` and a notebook show of a compiled function (``runtime/compiled.py``),
the default model, and how a batch call refuses a thread count that is not a positive
integer (one line naming the function and the value)."""

import re

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from tests.points import physical_points


@pytest.mark.parametrize("name,doc", [
    # x: 6 states, u: 2 voltages, p: every constant of the table (NP), d: 3 disturbances
    ("dynamics", "dynamics(x[6], u[2], p[{NP}], d[3]) -> x_dot[6]"),
    ("rk4_step", "rk4_step(x[6], u[2], p[{NP}], d[3], dt) -> x_next[6]"),  # dt: a scalar
    ("dynamics_jacobians", "dynamics_jacobians(x[6], u[2], p[{NP}], d[3]) -> "
                           "df_dx[6x6], df_du[6x2], df_dtheta[6x2]"),
    # xa: the states and (M_R, L_r); P, Q: their 8 x 8 covariances; y: 6 measurements
    ("ekf_predict", "ekf_predict(xa[8], P[8x8], u[2], p[{NP}], Q[8x8], dt) -> "
                    "xa_pred[8], P_pred[8x8]"),
    ("ekf_update", "ekf_update(xa_pred[8], P_pred[8x8], y[6], R_meas[6x6]) -> "
                   "xa[8], P[8x8], innovation[6]"),
    ("smc", "smc(x[6], ref[6], p_hat[{NP}], gains[4]) -> "
            "v_theta, v_delta, S_theta, S_delta, v_l, v_r"),
    ("geometry", "geometry(p[{NP}]) -> M, L, J_r, J"),
])
def test_signature_in_doc_and_repr(name, doc):
    doc = doc.format(NP=len(g.PARAM_NAMES))
    fn = getattr(g, name)
    assert fn.__doc__ == doc
    assert repr(fn) == f"<generated {doc}>"


def test_default_model_is_the_papers():
    m = g.model()
    assert m.name == "paper" and m.prefix == "sbr_paper"
    x, u, p, d = (physical_points(1, seed=5)[k][0] for k in "xupd")
    assert np.array_equal(m.dynamics(x, u, p, d), g.dynamics(x, u, p, d))


@pytest.mark.parametrize("threads", [True, 2.0, 0, -1, "2"])
def test_a_thread_count_must_be_a_positive_integer(threads):
    pts = physical_points(3, seed=2)
    with pytest.raises(ValueError, match=f"^dynamics: threads must be a positive integer, "
                                         f"got {re.escape(repr(threads))}$"):
        g.dynamics(pts["x"], pts["u"], pts["p"], pts["d"], threads=threads)


@pytest.mark.parametrize("k,arg,rows", [(0, "x", 6), (1, "u", 2), (2, "p", len(g.PARAM_NAMES)),
                                        (3, "d", 3)])
def test_a_float_for_a_vector_is_refused(k, arg, rows):
    """A Python float is one point of a scalar argument only (dt); for a vector it is the
    shape error, never a write into one entry of the call's buffer."""
    call = [physical_points(1, seed=4)[a][0] for a in "xupd"] + [1e-3]
    call[k] = 0.5
    with pytest.raises(ValueError, match=re.escape(
            f"rk4_step: argument {arg!r} has shape (), expected ({rows},) or (N, {rows}) for "
            "N points")):
        g.rk4_step(*call)


def test_a_float_scalar_is_read_and_a_wrong_scalar_named():
    x, u, p, d = (physical_points(1, seed=4)[k][0] for k in "xupd")
    assert np.array_equal(g.rk4_step(x, u, p, d, 1e-3), g.rk4_step(x, u, p, d, [1e-3]))
    assert not np.array_equal(g.rk4_step(x, u, p, d, 1e-3), g.rk4_step(x, u, p, d, 2e-3))
    with pytest.raises(ValueError, match=re.escape(
            "rk4_step: argument 'dt' has shape (2, 2), expected a scalar or (N,) for N points")):
        g.rk4_step(x, u, p, d, np.zeros((2, 2)))


def test_a_batch_of_integers_is_the_batch_of_their_floats():
    """Integer arrays are converted, in a batch as for one point (the C code reads doubles)."""
    pts = physical_points(4, seed=6)
    u_int = np.array([[1, -2], [3, 0], [0, 5], [-4, 1]])
    np.testing.assert_array_equal(
        g.dynamics(pts["x"], u_int, pts["p"], [0, 3, 0]),
        g.dynamics(pts["x"], u_int.astype(float), pts["p"], np.array([0.0, 3.0, 0.0])))
