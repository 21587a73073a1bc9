"""``codegen/sensor_functions.py`` on its own: a sensor set's CasADi functions built here in
the test process from the made-up plant of ``test_codegen_functions`` and a made-up set
(a biased gyro, a channel reading an acceleration, an encoder), against NumPy written out
by hand: the reading, the EKF's h at the model's accelerations, the masked update against
the dense Joseph form with H by central differences, and the bias-state prediction.

Independent of the derivation's sensor sets and of the committed ``generated/`` code (the
generated ones are checked against SymPy in ``test_sensors.py``)."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from sbr_codegen.codegen import functions as F
from sbr_codegen.codegen import sensor_functions as SF
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.sensors import Bias, Channel, SensorSet
from tests.test_codegen_functions import _toy_x_dot, toy_f, toy_rk4

NX, NXA = F.NX, F.NXA
I_MR, I_LR = F.EST_INDEX
P_NOM = np.array([c.nominal for c in S.TABLE])
b = sp.Symbol("b_toy", real=True)
TOY = SensorSet(
    channels=(Channel("gyro", "rad/s", S.theta_p_dot + b, "gyro"),
              Channel("accel", "m/s^2", S.R * S.theta_p_ddot + S.g * sp.sin(S.theta_p),
                      "accelerometer"),
              Channel("encoder", "rad", S.x_wm / S.R - S.theta_p, "encoder")),
    biases=(Bias(b, "gyro", "the gyro's offset"),))
M = len(TOY.channels)


def toy_h(x, p, x_dot, bias=0.0) -> np.ndarray:
    """TOY's channels by hand."""
    P = dict(zip(S.names(S.PARAMS), p, strict=True))
    return np.array([x[1] + bias, P["R"] * x_dot[1] + P["g"] * np.sin(x[0]),
                     x[2] / P["R"] - x[0]])


def toy_measure(xa, u, p) -> np.ndarray:
    """h(xa, u, p): the reading at the toy plant's f with the estimated rider."""
    q = p.copy()
    q[[I_MR, I_LR]] = xa[NX:NXA]
    x = xa[:NX]
    return toy_h(x, q, toy_f(x, u, q, np.zeros(3)), xa[NXA] if len(xa) > NXA else 0.0)


@pytest.fixture(scope="module")
def fns() -> dict[str, ca.Function]:
    plant = F.Plant.from_sympy(_toy_x_dot())
    return {f.name().removeprefix("toy_"): f
            for f in SF.sensor_functions("toy", plant, "toy", TOY)}


def _point(seed: int):
    rng = np.random.default_rng(seed)
    p = P_NOM.copy()
    p[I_MR], p[I_LR] = rng.uniform(20, 250), rng.uniform(0.3, 3)
    xa = np.r_[rng.uniform(-0.5, 0.5, NX), rng.uniform(20, 250), rng.uniform(0.3, 3),
               rng.uniform(-0.05, 0.05)]
    A = rng.normal(size=(NXA + 1, NXA + 1))
    P = A @ A.T / (NXA + 1) + 0.1 * np.eye(NXA + 1)
    return xa, P, rng.uniform(-10, 10, 2), p, rng


def test_the_functions_and_their_signatures(fns):
    sigs = SF.signatures("toy", TOY)
    assert set(fns) == set(sigs) == {"sense_toy", "measure_toy", "innovation_covariance_toy",
                                     "ekf_update_toy", "ekf_update_toy_bias",
                                     "ekf_predict_toy_bias"}
    for name, f in fns.items():
        args, outs = sigs[name]
        assert f.name_in() == [a for a, _, _ in args]
        for k, (_, r, c) in enumerate(outs):
            assert (f.size1_out(k), f.size2_out(k)) == (r, c) and f.nnz_out(k) == r * c


def test_each_argument_has_the_name_and_shape_the_callers_pass(fns):
    """The interface the runtime and the export call, written out: each function's
    arguments in order, each a column of its vector's length or a square matrix over the
    state it updates (the augmented state, with the set's bias where the function carries
    it: the plain update keeps the full-state EKF's size)."""
    m, nb = len(TOY.channels), len(TOY.biases)
    full = {"sense": ["x", "u", "p", "x_dot"], "measure": ["xa", "u", "p"],
            "innovation_covariance": ["xa", "P", "r_meas", "u", "p"],
            "ekf_update": ["xa_pred", "P_pred", "z", "r_meas", "valid", "u", "p"],
            "ekf_predict": ["xa", "P", "u", "p", "Q", "dt"]}
    for short, f in fns.items():
        kind = next(k for k in full if short.startswith(k + "_"))
        n = NXA if short == "ekf_update_toy" else NXA + nb
        shape = {"x": (NX, 1), "x_dot": (NX, 1), "u": (F.NU, 1), "p": (F.NP, 1),
                 "xa": (n, 1), "xa_pred": (n, 1), "P": (n, n), "P_pred": (n, n), "Q": (n, n),
                 "z": (m, 1), "r_meas": (m, 1), "valid": (m, 1), "dt": (1, 1)}
        assert f.name_in() == full[kind], short
        assert [(f.size1_in(k), f.size2_in(k)) for k in range(f.n_in())] == [
            shape[a] for a in full[kind]], short


@pytest.mark.parametrize("seed", range(3))
def test_sense_reads_the_given_derivative_and_no_bias(fns, seed):
    xa, _, u, p, rng = _point(seed)
    x_dot = rng.uniform(-5, 5, NX)
    got = np.array(fns["sense_toy"](xa[:NX], u, p, x_dot)).ravel()
    assert got == pytest.approx(toy_h(xa[:NX], p, x_dot), rel=1e-14, abs=1e-14)


@pytest.mark.parametrize("seed", range(3))
def test_measure_is_h_at_the_models_accelerations(fns, seed):
    xa, _, u, p, _ = _point(seed)
    got = np.array(fns["measure_toy"](xa, u, p)).ravel()  # xa with the bias state
    # rel 1e-13: one evaluation of the same expressions in a different order
    assert got == pytest.approx(toy_measure(xa, u, p), rel=1e-13, abs=1e-13)


def _jacobian(xp, u, p):
    """dh/dxa by central differences."""
    n = len(xp)
    H = np.empty((M, n))
    for j in range(n):
        step = 1e-6 * max(1.0, abs(xp[j]))
        e = np.zeros(n)
        e[j] = step
        H[:, j] = (toy_measure(xp + e, u, p) - toy_measure(xp - e, u, p)) / (2 * step)
    return H


def _dense_update(xp, Pp, z, r, valid, u, p):
    """The batch Joseph update over the valid channels, H by central differences."""
    n, h0, H = len(xp), toy_measure(xp, u, p), _jacobian(xp, u, p)
    on = np.flatnonzero(valid)
    Hv, R = H[on], np.diag(r[on])
    K = Pp @ Hv.T @ np.linalg.inv(Hv @ Pp @ Hv.T + R)
    I_KH = np.eye(n) - K @ Hv
    return xp + K @ (z - h0)[on], I_KH @ Pp @ I_KH.T + K @ R @ K.T


@pytest.mark.parametrize("with_bias", [False, True])
@pytest.mark.parametrize("valid", [(1, 1, 1), (1, 0, 1), (0, 1, 0)])
def test_the_masked_update_is_the_dense_joseph_form_over_the_valid_channels(
        fns, with_bias, valid):
    xa, P, u, p, rng = _point(7)
    n = NXA + 1 if with_bias else NXA
    xp, Pp = xa[:n], P[:n, :n]
    z = toy_measure(xp, u, p) + rng.normal(0, 0.1, M)
    r = rng.uniform(0.01, 0.1, M)
    valid = np.array(valid, float)
    f = fns["ekf_update_toy_bias" if with_bias else "ekf_update_toy"]
    x_new, P_new, nu = (np.array(o) for o in f(xp, Pp, z, r, valid, u, p))
    want_x, want_P = _dense_update(xp, Pp, z, r, valid, u, p)
    # 1e-7: H by central differences (truncation ~ step^2 |h'''|, rounding ~ eps / step)
    assert x_new.ravel() == pytest.approx(want_x, rel=1e-7, abs=1e-7)
    assert P_new == pytest.approx(want_P, rel=1e-7, abs=1e-7)
    assert nu.ravel() == pytest.approx(valid * (z - toy_measure(xp, u, p)), abs=1e-12)


def test_the_innovation_covariance_is_h_p_ht_plus_r(fns):
    xa, P, u, p, rng = _point(5)  # xa with the bias state, as the function reads it
    r = rng.uniform(0.01, 0.1, M)
    H = _jacobian(xa, u, p)
    S = np.array(fns["innovation_covariance_toy"](xa, P, r, u, p))
    # 1e-7: H by central differences, as above
    assert S == pytest.approx(H @ P @ H.T + np.diag(r), rel=1e-7, abs=1e-7)
    assert np.array_equal(S, S.T)


def test_no_valid_channel_leaves_the_prediction_exactly(fns):
    xa, P, u, p, _ = _point(11)
    z = toy_measure(xa, u, p) + 1.0
    x_new, P_new, nu = (np.array(o) for o in fns["ekf_update_toy_bias"](
        xa, P, z, np.full(M, 0.05), np.zeros(M), u, p))
    assert np.array_equal(x_new.ravel(), xa) and np.array_equal(P_new, P)
    assert not nu.any()


def test_the_rider_estimate_is_projected_and_the_bias_is_not(fns):
    xa, P, u, p, _ = _point(13)
    xa[NX], xa[NXA] = 1e-3, -0.04  # a small rider mass; a negative bias
    z = toy_measure(xa, u, p)
    z[0] += 50.0  # a large gyro innovation pushes both across zero
    x_new = np.array(fns["ekf_update_toy_bias"](xa, P, z, np.full(M, 1e-4), np.ones(M),
                                                u, p)[0]).ravel()
    want, _ = _dense_update(xa, P, z, np.full(M, 1e-4), np.ones(M), u, p)
    assert x_new[NX:NXA] == pytest.approx(np.maximum(want[NX:NXA], 0.0), abs=1e-6)
    assert x_new[NXA] == pytest.approx(want[NXA], rel=1e-6)  # signed: never projected


def test_the_bias_prediction_carries_the_bias_and_its_covariance(fns):
    xa, P, u, p, rng = _point(17)
    dt = 1e-3
    A = rng.normal(size=(NXA + 1, NXA + 1))
    Q = A @ A.T * 1e-6
    x_pred, P_pred = (np.array(o) for o in fns["ekf_predict_toy_bias"](xa, P, u, p, Q, dt))

    def phi(v):  # the augmented RK4 map, the rider and the bias held
        q = p.copy()
        q[[I_MR, I_LR]] = v[NX:NXA]
        return np.r_[toy_rk4(v[:NX], u, q, np.zeros(3), dt), v[NX:]]

    Fd = np.empty((NXA + 1, NXA + 1))
    for j in range(NXA + 1):
        e = np.zeros(NXA + 1)
        e[j] = 1e-6 * max(1.0, abs(xa[j]))
        Fd[:, j] = (phi(xa + e) - phi(xa - e)) / (2 * e[j])
    assert x_pred.ravel() == pytest.approx(phi(xa), rel=1e-13, abs=1e-13)
    assert x_pred.ravel()[NXA] == xa[NXA]  # a random walk: predicted unchanged, exactly
    # 1e-7: F by central differences, as above
    assert P_pred == pytest.approx(Fd @ P @ Fd.T + Q, rel=1e-7, abs=1e-9)
