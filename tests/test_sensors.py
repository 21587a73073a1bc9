"""The sensor sets (derivation/sensors/) against independent paths: their h worked by hand
at chosen states, the generated sense / measure against SymPy, the generated update's
Jacobian against central differences (through the dense Joseph form in NumPy), and the
manifest's registry against the derivation."""

import numpy as np
import pytest
import sympy as sp

from sbr_codegen.derivation import newton, sensors
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.sensors import imu_encoders as IE
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sensors as registry
from tests.points import physical_points

SET = IE.sensors()
CH = {c.name: c.h for c in SET.channels}
NAMES = tuple(CH)
N = 300
G = S.NOMINAL["g"]
MODEL = g.model("paper")
ACC = {S.theta_p_ddot: newton.accelerations()[0], S.x_wm_ddot: newton.accelerations()[1],
       S.delta_ddot: newton.accelerations()[2]}


def _at(expr, **values):
    """expr at the named state / acceleration values, the other constants nominal."""
    subs = {**{c.symbol: c.nominal for c in S.TABLE}, **dict.fromkeys(S.STATE, 0),
            **dict.fromkeys(sensors.ACCELERATIONS, 0), IE.b_gyro_pitch: 0, IE.b_gyro_yaw: 0}
    subs.update({sp.Symbol(k, real=True): v for k, v in values.items()})
    return float(expr.subs(subs))


def test_an_imu_at_rest_reads_gravity_along_its_axes():
    """Upright at rest: accel = (0, g); tilted by theta at rest: (-g sin, g cos) (gravity
    in the chassis frame); on a slope alpha, upright in its frame, gravity leans back by
    alpha: (g sin alpha, g cos alpha)."""
    assert _at(CH["accel_x"]) == 0 and _at(CH["accel_z"]) == pytest.approx(G, rel=1e-15)
    th = 0.3
    assert _at(CH["accel_x"], theta_p=th) == pytest.approx(-G * np.sin(th), rel=1e-14)
    assert _at(CH["accel_z"], theta_p=th) == pytest.approx(G * np.cos(th), rel=1e-14)
    assert _at(CH["accel_x"], alpha_slope=0.1) == pytest.approx(G * np.sin(0.1), rel=1e-14)


def test_the_accelerometer_reads_the_imus_motion():
    """Worked by hand at theta = 0: a forward acceleration a and a pitch acceleration
    alpha give accel_x = a + h_imu alpha; a pitch rate w gives the centripetal
    accel_z = g - h_imu w^2; a yaw rate at theta != 0 the centripetal of the IMU's lead."""
    l = S.NOMINAL["h_imu"]
    assert _at(CH["accel_x"], x_wm_ddot=2.0, theta_p_ddot=3.0) == pytest.approx(2 + 3 * l)
    assert _at(CH["accel_z"], theta_p_dot=2.0) == pytest.approx(G - 4 * l)
    th, r = 0.2, 1.5
    lead = l * np.sin(th)  # the IMU ahead of the axle, circling at the yaw rate
    f_x = _at(CH["accel_x"], theta_p=th, delta_dot=r) - _at(CH["accel_x"], theta_p=th)
    f_z = _at(CH["accel_z"], theta_p=th, delta_dot=r) - _at(CH["accel_z"], theta_p=th)
    assert (f_x, f_z) == pytest.approx((-lead * r**2 * np.cos(th), -lead * r**2 * np.sin(th)))


def test_gyros_and_encoders_by_hand():
    """A pitch rate reads on the y gyro; a turn to the right (delta_dot > 0) reads negative
    on the z gyro (counter-clockwise positive), less by cos(theta) when tilted; rolling
    forward x turns each wheel by x / R relative to the chassis, minus the chassis pitch;
    a yaw delta runs the left wheel ahead by D tan(delta) / 2 (Eq 21)."""
    assert _at(CH["gyro_pitch"], theta_p_dot=0.7) == pytest.approx(0.7)
    assert _at(CH["gyro_yaw"], delta_dot=0.5, theta_p=0.4) == pytest.approx(-0.5 * np.cos(0.4))
    R, D = S.NOMINAL["R"], S.NOMINAL["D"]
    assert _at(CH["encoder_left"], x_wm=1.0, theta_p=0.1) == pytest.approx(1 / R - 0.1)
    assert _at(CH["encoder_left"], delta=0.2) == pytest.approx(D * np.tan(0.2) / 2 / R)
    assert _at(CH["encoder_right"], delta=0.2) == pytest.approx(-D * np.tan(0.2) / 2 / R)


def test_a_sensor_set_refuses_symbols_it_cannot_read():
    with pytest.raises(ValueError, match="outside the state"):
        sensors.SensorSet((sensors.Channel("c", "m", S.theta_p + sp.Symbol("q")),))
    with pytest.raises(ValueError, match="kind"):
        sensors.SensorSet((sensors.Channel("c", "m", S.theta_p, "lidar"),))
    with pytest.raises(ValueError, match="no channel"):
        sensors.SensorSet((sensors.Channel("c", "m", S.theta_p),),
                          (sensors.Bias(IE.b_gyro_pitch, "d", "?"),))
    assert sensors.sets()["full_state"].is_full_state and not SET.is_full_state


def test_the_registry_is_the_derivations():
    for name, s in sensors.sets().items():
        r = registry.sensor_set(name)
        assert r.channels == tuple(c.name for c in s.channels)
        assert r.kinds == tuple(c.kind for c in s.channels)
        assert r.biases == tuple(b.symbol.name for b in s.biases)
        assert r.full_state is s.is_full_state
    assert registry.sensor_set("imu_encoders").raw_units[-2:] == ("count", "count")
    assert registry.log_columns("imu_encoders") == ("t", "v_theta", "v_delta", *NAMES)
    with pytest.raises(ValueError, match="known: full_state, imu_encoders"):
        registry.sensor_set("lidar")


@pytest.fixture(scope="module")
def pts():
    p = physical_points(N, seed=23)
    rng = np.random.default_rng(5)
    p["b"] = rng.normal(0, 0.05, (N, 2))
    p["x_dot"] = rng.uniform(-5, 5, (N, 6))
    return p


def _rel(a, b):
    return np.abs(a - b) / np.maximum(1.0, np.abs(b))


def test_generated_sense_is_the_sympy_h(pts):
    """sense(x, u, p, x_dot): h with the accelerations given, biases zero (to 1e-13 of
    max(1, |h|): a few roundings of terms of size ~g)."""
    h = sp.lambdify(S.STATE + S.PARAMS + sensors.ACCELERATIONS,
                    [e.subs({IE.b_gyro_pitch: 0, IE.b_gyro_yaw: 0}) for e in CH.values()])
    sense = MODEL.sense_imu_encoders
    for i in range(N):
        x, u, p, xd = pts["x"][i], pts["u"][i], pts["p"][i], pts["x_dot"][i]
        want = np.array(h(*x, *p, xd[1], xd[3], xd[5]))
        assert _rel(sense(x, u, p, xd), want).max() <= 1e-13


def test_generated_measure_is_h_at_the_models_accelerations(pts):
    """measure(xa, u, p): h at Eqs 52, 53, 58 (d = 0) with the estimated rider of xa and
    the biases of xa, against SymPy (1e-11 of max(1, |h|): Eqs 52-53 are large sums)."""
    exprs = [e.xreplace(ACC).subs(dict.fromkeys(S.DISTURBANCE, 0)) for e in CH.values()]
    h = sp.lambdify(S.STATE + S.INPUT + S.PARAMS + SET.bias_symbols, exprs)
    measure = MODEL.measure_imu_encoders
    for i in range(N):
        x, u, p, b = pts["x"][i], pts["u"][i], pts["p"][i], pts["b"][i]
        theta = p[list(g.ESTIMATED_INDEX)]
        p_other = p.copy()
        p_other[list(g.ESTIMATED_INDEX)] = [80.0, 1.8]  # p's rider is not the estimate's
        got = measure(np.r_[x, theta, b], u, p_other)
        assert _rel(got, np.array(h(*x, *u, *p, *b))).max() <= 1e-11


def test_the_updates_jacobian_is_h_differentiated(pts):
    """ekf_update_imu_encoders_bias against the dense Joseph form in NumPy with H by central
    differences of the generated measure (step 1e-6 of each entry's scale: truncation
    ~1e-12 of H, rounding ~1e-10; the posteriors then agree to 1e-7 of their scales)."""
    update = MODEL.ekf_update_imu_encoders_bias
    measure = MODEL.measure_imu_encoders
    rng = np.random.default_rng(3)
    for i in range(40):
        x, u, p, b = pts["x"][i], pts["u"][i] / 4, pts["p"][i], pts["b"][i]
        x[[0, 4]] /= 4  # away from the tan(delta) pole of Eq 21
        xa = np.r_[x, max(p[g.ESTIMATED_INDEX[0]], 10.0), max(p[g.ESTIMATED_INDEX[1]], 0.5), b]
        A = rng.normal(size=(10, 10))
        scale = np.r_[np.full(6, 1e-2), 10.0, 0.3, 1e-3, 1e-3]
        P = (A @ A.T / 10 + np.eye(10)) * np.outer(scale, scale)
        r = rng.uniform(0.5, 2.0, 6) * 1e-4
        z = measure(xa, u, p) + rng.normal(size=6) * 1e-2
        H = np.empty((6, 10))
        for j in range(10):
            e = np.zeros(10)
            e[j] = 1e-6 * max(1.0, abs(xa[j]))
            H[:, j] = (measure(xa + e, u, p) - measure(xa - e, u, p)) / (2 * e[j])
        K = np.linalg.solve(H @ P @ H.T + np.diag(r), H @ P).T
        I_KH = np.eye(10) - K @ H
        want_x, want_P = xa + K @ (z - measure(xa, u, p)), I_KH @ P @ I_KH.T + K @ np.diag(r) @ K.T
        got_x, got_P, innov = update(xa, P, z, r, np.ones(6), u, p)
        d = np.sqrt(np.diag(P))
        assert (np.abs(got_x - want_x) / (np.abs(xa) + d)).max() <= 1e-7
        assert (np.abs(got_P - want_P) / np.outer(d, d)).max() <= 1e-7
        np.testing.assert_allclose(innov, z - measure(xa, u, p), rtol=1e-12, atol=1e-13)


def test_an_invalid_channel_is_skipped_exactly(pts):
    """valid = 0 on a channel: the update is the update without that channel (the set of
    the other five, to rounding), whatever its reading; all invalid: the prediction
    passes through bit for bit."""
    update = MODEL.ekf_update_imu_encoders
    measure = MODEL.measure_imu_encoders
    x, u, p = pts["x"][0] / 4, pts["u"][0] / 4, pts["p"][0]
    xa = np.r_[x, 90.0, 1.5]
    P = np.diag(np.r_[np.full(6, 1e-4), 100.0, 0.1])
    z = measure(np.r_[xa, 0, 0], u, p) + 1e-3
    r = np.full(6, 1e-6)
    none = update(xa, P, z + 1e6, r, np.zeros(6), u, p)
    np.testing.assert_array_equal(none[0], xa)
    np.testing.assert_array_equal(none[1], P)
    np.testing.assert_array_equal(none[2], np.zeros(6))
    mask = np.ones(6)
    mask[2] = 0
    skip = update(xa, P, np.where(mask > 0, z, 1e6), r, mask, u, p)
    # the same five channels with the third given an enormous variance instead
    huge = update(xa, P, z, np.where(mask > 0, r, 1e30), np.ones(6), u, p)
    np.testing.assert_allclose(skip[0], huge[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(skip[1], huge[1], rtol=1e-9, atol=1e-20)
    assert skip[2][2] == 0.0
