"""The generated EKF prediction against the formula it replaces, evaluated independently.

The generated ``ekf_predict`` propagates the RK4 sensitivities stage by stage and forms
F P F^T from its blocks (``functions.Plant.rk4_augmented``). Here the prediction is
built the plain way, from the derivation's x_dot as derived (no cancelled rows): the RK4
map of the augmented state, F its full CasADi AD Jacobian, P_pred = F P F^T + Q.
"""

import casadi as ca
import numpy as np
import pytest

from sbr_codegen.codegen.sympy2casadi import Translator, bind
from sbr_codegen.derivation import newton
from sbr_codegen.derivation import symbols as S
from sbr_codegen.runtime import compiled as g
from tests.points import physical_points

NX, NXA = 6, 8
N = 300


@pytest.fixture(scope="module")
def plain_predict() -> ca.Function:
    xa, P, u, p = ca.SX.sym("xa", NXA), ca.SX.sym("P", NXA, NXA), ca.SX.sym("u", 2), \
        ca.SX.sym("p", len(S.PARAMS))
    Q, dt = ca.SX.sym("Q", NXA, NXA), ca.SX.sym("dt")
    x, theta = xa[:NX], xa[NX:]
    p_est = [p[i] for i in range(len(S.PARAMS))]
    p_est[S.PARAMS.index(S.M_R)], p_est[S.PARAMS.index(S.L_r)] = theta[0], theta[1]
    z, uz, pz = ca.SX.sym("z", NX), ca.SX.sym("u", 2), ca.SX.sym("p", len(S.PARAMS))
    tr = Translator({**bind(S.STATE, z), **bind(S.INPUT, uz), **bind(S.PARAMS, pz),
                     **bind(S.DISTURBANCE, ca.SX.zeros(3))})
    f_z = ca.Function("f", [z, uz, pz],
                      [ca.vertcat(*[tr(e) for e in newton.state_derivative()])])

    def f(at):
        return f_z(at, u, ca.vertcat(*p_est))

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    xa_next = ca.vertcat(x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), theta)
    F = ca.jacobian(xa_next, xa)
    return ca.Function("plain", [xa, P, u, p, Q, dt], [xa_next, F @ P @ F.T + Q])


def _spd(rng, scales: np.ndarray) -> np.ndarray:
    """A random SPD matrix with the given standard deviations and random correlations."""
    A = rng.normal(size=(len(scales), len(scales) + 2))
    C = A @ A.T
    d = np.sqrt(np.diag(C))
    return (C / np.outer(d, d)) * np.outer(scales, scales)


def test_generated_prediction_equals_the_plain_ad_formula(plain_predict):
    pts = physical_points(N, seed=21)
    rng = np.random.default_rng(22)
    worst = 0.0
    for i in range(N):
        x, u, p = pts["x"][i], pts["u"][i], pts["p"][i]
        theta = [rng.uniform(0, 250), rng.uniform(0, 3)]
        xa = np.r_[x, theta]
        P = _spd(rng, 10.0 ** rng.uniform(-5, 1.5, NXA))
        Q = _spd(rng, 10.0 ** rng.uniform(-8, -2, NXA))
        dt = 10.0 ** rng.uniform(-4, -2)
        want = [np.array(v) for v in plain_predict(xa, P, u, p, Q, dt)]
        got = g.ekf_predict(xa, P, u, p, Q, dt)
        for a, b in zip(got, want, strict=True):
            b = b.reshape(a.shape, order="F")
            rel = np.abs(a - b) / np.abs(b)
            worst = max(worst, rel.max())
    assert worst <= 1e-12, worst
