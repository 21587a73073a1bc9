"""Runs with a robot's sensors (``[sensors] sensor_set = "imu_encoders"``) and motors
(``[actuators]``): what reaches the EKF, recomputed here from the run's own true states with
the generated functions (noise, bias, counts, delay, lost readings), the controller on the
estimate, the motors' dead zone and dry friction, MuJoCo's own sensor elements against the
generated h, and the settings' refusals."""

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sensing, sim
from sbr_codegen.runtime.plants import mujoco as mj
from sbr_codegen.runtime.scenario import ScenarioError, load_case
from sbr_codegen.runtime.sensors import sensor_set

PAPER = g.model("paper")
SENSE, MEASURE = PAPER.sense_imu_encoders, PAPER.measure_imu_encoders
CHANNELS = sensor_set("imu_encoders").channels
ACCEL = [CHANNELS.index("accel_x"), CHANNELS.index("accel_z")]
ENC = [CHANNELS.index("encoder_left"), CHANNELS.index("encoder_right")]
IDEAL = dict(gyro_noise_density=0.0, accel_noise_density=0.0, gyro_bias_std=0.0,
             gyro_bias_walk=0.0, counts_per_rev=2**30)


def _case(duration=2.0, **changes):
    return load_case(1).with_changes(duration=duration, sensor_set="imu_encoders", **changes)


def _readings(sc, run):
    """What the rollout should have delivered, from the run's true states: the plant's
    dynamics at x_k with u_{k-1} (Eqs 52, 53, 58 of the paper plant), the generated sense,
    each encoder relative to its start, the offsets, whole counts; not yet delayed."""
    n, p = len(run.u), sc.plant_params()
    X, U = run.x[:n], np.vstack([[0.0, 0.0], run.u[:-1]])
    raw = SENSE(X, U, p, g.dynamics(X, U, p, np.zeros(3)))
    raw[:, ENC] -= raw[0, ENC]
    raw += sensing.offsets(sc, sensor_set("imu_encoders"), sc.n_steps)[:n]
    raw[:, ENC] = np.rint(raw[:, ENC] / sensing.quantum(sc))
    return raw


def test_the_ekf_reads_the_plants_sensors_with_noise_bias_and_counts():
    """Noise and bias on (the defaults: ICM-42688-P, drawn offsets), encoder counts: every
    delivered reading is the recomputed one, bit for bit (the same generated functions,
    the same offsets, round half to even either way); encoder readings are whole counts."""
    sc = _case()
    run = sim.simulate(sc, "ESMC")
    assert run.fell_at is None and run.z_valid.all() and run.skipped == 0
    np.testing.assert_array_equal(run.z, _readings(sc, run))
    counts = run.z[:, ENC]
    assert np.array_equal(counts, np.round(counts)) and np.abs(counts).max() > 3
    assert np.isfinite(run.xhat).all() and run.xhat.shape == (len(run.u), 10)


def test_a_one_sample_delay_shifts_the_readings_by_one_period():
    """With delay = 1 the EKF gets at period k the reading taken at k - 1 (nothing at 0:
    skipped, all six channels), and its innovation follows it: the controller runs a
    period behind on every sensor."""
    sc = _case(delay=1)
    run = sim.simulate(sc, "ESMC")
    want = _readings(sc, run)
    assert not run.z_valid[0].any() and run.z_valid[1:].all() and run.skipped == 6
    np.testing.assert_array_equal(run.z[1:], want[:-1])
    undelayed = sim.simulate(_case(), "ESMC")
    assert not np.array_equal(run.u, undelayed.u)


def test_every_accelerometer_sample_lost_for_a_second():
    """The accelerometer drops out from 0.5 s to 1.5 s: 2 x 1000 readings skipped, the EKF
    predicts through them on the other channels, the run stays upright and finite."""
    sc = _case(duration=3.0, drop_kind="accelerometer", drop_start=0.5, drop_duration=1.0)
    run = sim.simulate(sc, "ESMC")
    lost = ~run.z_valid
    assert run.skipped == 2000 and lost[:, ACCEL].sum() == 2000 and lost.sum() == 2000
    t = run.t[:len(run.u)]
    assert lost[(t >= 0.5) & (t < 1.5)][:, ACCEL].all()
    assert run.fell_at is None and np.isfinite(run.u).all() and np.isfinite(run.xhat).all()
    assert np.array_equal(run.z[lost], np.zeros(lost.sum()))
    assert sim.summarize(sc, "ESMC")["skipped"] == 2000


def test_readings_lost_at_random_are_counted():
    sc = _case(drop_rate=0.2)
    run = sim.simulate(sc, "ESMC")
    frac = run.skipped / run.z_valid.size
    assert 0.18 < frac < 0.22 and run.fell_at is None  # 12,000 Bernoulli(0.2): 4 sigma


def test_the_ekf_estimates_the_gyro_biases():
    """The drawn bias of each gyro (0.5 deg/s std) is found within 3 posterior sigmas
    after 10 s; without bias states the same run's pitch estimate is worse."""
    sc = _case(duration=10.0)
    b = sensing.drawn_biases(sc)
    run = sim.simulate(sc, "ESMC")
    assert np.abs(b).min() > 1e-3  # this seed draws offsets that matter
    pr = sim.prepare(sc, "ESMC")
    assert pr.xa0.shape == (10,) and pr.P0[8, 8] == pytest.approx(sc.sensors.gyro_bias_std**2)
    err = np.abs(run.xhat[-1, 8:] - b)
    assert (err < 0.1 * np.abs(b)).all(), (run.xhat[-1, 8:], b)
    without = sim.simulate(sc.with_changes(bias_states=False), "ESMC")
    assert without.xhat.shape[1] == 8
    pitch = [np.abs(r.xhat[5000:, 0] - r.x[5000:len(r.u), 0]).mean() for r in (run, without)]
    assert pitch[0] < pitch[1]


@pytest.mark.parametrize("controller", ["ESMC", "SMC", "LQR", "ELQR"])
def test_every_controller_runs_on_the_estimate(controller):
    """Case 3 (K_theta = 50, which holds with every controller on full state) with the
    robot's sensors, noise, bias, counts, a sample of delay and a 0.05 V dead zone: every
    controller runs on the EKF's estimate, nothing non-finite, the estimate tracks the
    true pitch (to the few mrad the noise and the delay leave)."""
    sc = load_case(3).with_changes(duration=3.0, sensor_set="imu_encoders", delay=1,
                                   deadband=0.05)
    run = sim.simulate(sc, controller)
    assert np.isfinite(run.u).all() and np.isfinite(run.xhat).all()
    assert run.fell_at is None
    assert np.abs(run.xhat[1:, 0] - run.x[1:len(run.u), 0]).max() < 5e-3


def test_the_full_state_keeps_its_loop():
    """The default (full_state) builds no sensing and no actuators: today's loop."""
    pr = sim.prepare(load_case(1).with_changes(duration=0.1), "ESMC")
    assert pr.sensing is None and pr.actuators is None and not pr.cfg.sensing
    assert pr.xa0.shape == (8,)
    run = sim.simulate(load_case(1).with_changes(duration=0.1), "ESMC")
    assert run.xhat is None and run.z is None and run.skipped == 0


def _replay(sc, run, volts):
    """x_{k+1} from x_k with the plant's rk4 at the voltages ``volts(x_k, u_k)``."""
    p = sc.plant_params()
    n = len(run.u)
    U = np.array([volts(run.x[k], run.u[k]) for k in range(n)])
    return g.rk4_step(run.x[:n], U, p, np.zeros(3), sc.simulation.Ts)


def _wheels(v):
    vl, vr = (v[0] + v[1]) / 2, (v[0] - v[1]) / 2  # Eqs 50-51
    return np.array([vl, vr])


def test_the_driver_dead_zone_reaches_the_plant():
    """deadband = 0.3 V: each wheel gets sign(v) max(|v| - 0.3, 0); the plant's step from
    the recorded states with those voltages gives the next recorded state bit for bit."""
    sc = load_case(1).with_changes(duration=0.5, deadband=0.3)
    run = sim.simulate(sc, "ESMC")

    def dead(x, u):
        w = _wheels(u)
        w = np.sign(w) * np.maximum(np.abs(w) - 0.3, 0.0)
        return np.array([w[0] + w[1], w[0] - w[1]])

    np.testing.assert_array_equal(_replay(sc, run, dead), run.x[1:])
    assert (np.abs(_wheels(run.u.T)) < 0.3).any()  # the zone is entered


def test_the_motors_dry_friction_is_a_voltage_against_the_wheels_speed():
    """coulomb_torque T_c: the plant's voltage is v - (r T_c / K_m) clip(omega / w_c, -1, 1)
    with omega each wheel's speed relative to the chassis (Eqs 14-15, 21 differentiated,
    written out here in NumPy): the recorded states follow (to rounding: 1e-15)."""
    sc = load_case(1).with_changes(duration=0.5, coulomb_torque=0.05, coulomb_speed=0.02)
    run = sim.simulate(sc, "ESMC")
    p = dict(zip(g.PARAM_NAMES, sc.plant_params(), strict=True))

    def rub(x, u):
        sec2 = 1 + np.tan(x[4]) ** 2
        omega = np.array([(x[3] + s * p["D"] / 2 * sec2 * x[5]) / p["R"] - x[1]
                          for s in (1, -1)])
        w = _wheels(u) - p["r"] * 0.05 / p["K_m"] * np.clip(omega / 0.02, -1, 1)
        return np.array([w[0] + w[1], w[0] - w[1]])

    np.testing.assert_allclose(_replay(sc, run, rub), run.x[1:], rtol=0, atol=1e-15)
    free = sim.simulate(load_case(1).with_changes(duration=0.5), "ESMC")
    assert not np.array_equal(free.x, run.x)


def test_a_batch_of_sensing_runs_is_the_single_runs():
    sc = _case(duration=1.0, delay=2)
    preps = [sim.prepare(sc, c) for c in ("ESMC", "SMC", "ESMC")]
    batch = sim.simulate_batch(preps, 2)
    for c, s in zip(("ESMC", "SMC", "ESMC"), batch, strict=True):
        assert s == sim.summarize(sc, c)
    assert batch[0]["skipped"] == 12


@pytest.mark.parametrize("change,match", [
    ({"delay": 1}, "not allowed with sensor_set = full_state"),
    ({"drop_kind": "gyro"}, "not allowed with sensor_set = full_state"),
    ({"sensor_set": "imu_encoders", "drop_kind": "state"}, "drop_kind"),
    ({"sensor_set": "lidar"}, "one of full_state, imu_encoders"),
    ({"delay": 1001}, "0-1000"),
    ({"counts_per_rev": 0}, "integer >= 1"),
    ({"drop_rate": 1.5}, "probability"),
])
def test_settings_that_cannot_run_are_refused(change, match):
    with pytest.raises(ScenarioError, match=match):
        load_case(1).with_changes(**change)


needs_mujoco = pytest.mark.skipif(mj.missing() is not None, reason="the mujoco extra")


@needs_mujoco
def test_mujoco_gyros_read_the_generated_h_at_placed_states():
    """At 20 placed states and inputs the twin's gyro elements read the generated h (the
    angular velocity in the chassis frame: exact, to rounding)."""
    sc = load_case(1).with_changes(model="mujoco", sensor_set="imu_encoders")
    p = sc.plant_params()
    run = mj.plant(sc, p)
    run.attach(sensor_set("imu_encoders"))
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = np.r_[rng.uniform(-0.3, 0.3), rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5),
                  rng.uniform(-1, 1)]
        u = rng.uniform(-5, 5, 2)
        x_dot = run.derivative(x, u)
        np.testing.assert_allclose(run.sense()[:2], SENSE(run.measure(), u, p, x_dot)[:2],
                                   rtol=0, atol=1e-15)


@needs_mujoco
def test_mujoco_sensors_along_a_run_read_the_generated_h():
    """ESMC on the twin with ideal sensors (no noise, no bias, 2^30 counts) and a 0.3 rad
    yaw reference at 0.5 Hz: each delivered reading against the generated sense at the
    run's own states, the accelerations from MuJoCo's velocity steps (v_k - v_{k-1}) / Ts
    (MuJoCo's acceleration one step earlier than the reading's: off by up to a step's
    change of the reading, the tolerance); the encoders against Eq 21 with the arc D delta / 2
    the twin's wheels turn through instead of D tan(delta) / 2 (what the paper's Eq 21 gets
    wrong at large yaw), and the wheel rolling on R less half the floor's give (runtime/
    plants/mujoco.py): 1e-4 relative."""
    sc = _case(duration=3.0, model="mujoco", delta_amplitude=0.3, delta_frequency=0.5,
               **IDEAL)
    run = sim.simulate(sc, "ESMC")
    assert run.fell_at is None
    p, Ts, n = sc.plant_params(), sc.simulation.Ts, len(run.u)
    X = run.x[:n]
    x_dot = np.zeros_like(X)
    x_dot[1:, [1, 3, 5]] = np.diff(X[:, [1, 3, 5]], axis=0) / Ts
    want = SENSE(X, np.vstack([[0.0, 0.0], run.u[:-1]]), p, x_dot)
    got = run.z.copy()
    got[:, ENC] = got[:, ENC] * sensing.quantum(sc) + want[0, ENC]
    np.testing.assert_allclose(got[:, :2], want[:, :2], rtol=0, atol=1e-9)
    settled = slice(100, None)  # after the first 0.1 s (the reaching transient)
    step = np.abs(np.diff(want[settled, ACCEL], axis=0)).max(axis=0)
    assert (np.abs(got[settled, ACCEL] - want[settled, ACCEL]).max(axis=0) <= step).all()
    D, R = p[g.PARAM_NAMES.index("D")], p[g.PARAM_NAMES.index("R")]
    arc = D / (2 * R) * (np.tan(X[:, 4]) - X[:, 4])
    assert np.abs(X[:, 4]).max() > 0.25 and np.abs(arc).max() > 0.01  # tan bites
    for k, sign in zip(ENC, (1, -1), strict=True):
        err = got[:, k] - (want[:, k] - sign * arc)
        assert np.abs(err).max() <= 1e-4 * np.abs(want[:, k]).max() + 1e-8


def test_a_run_whose_signals_bring_no_offsets_draws_its_own():
    """``sim.prepare`` with signals of one's own that lack the readings' offsets: the run's
    sensing draws them itself, the same draw as a batch shares."""
    sc = _case(0.2)
    signals = {k: v for k, v in sim.run_signals(sc).items() if k != "offsets"}
    pr = sim.prepare(sc, "ESMC", signals=signals)
    want = sensing.offsets(sc, sensor_set("imu_encoders"), sc.n_steps)
    assert np.array_equal(pr.sensing.arrays["offsets"], want)
