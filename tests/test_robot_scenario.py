"""The scenario ``robot_sensors`` (issue 22's "done when"): imu_encoders with defaults.toml's
noise, gyro biases and counts, one sample of delay, lost readings, the motors' dead zone and
dry friction; every controller runs on both plants, each run to its end or to a clean fall,
with nothing non-finite, the lost and late readings counted and the encoders in whole
counts; ESMC and SMC stay upright on the generated plant over the scenario's 60 s
(measured there: LQR falls at 14.3 s, ELQR stays up; on MuJoCo every controller falls,
ELQR first at 3.6 s, ESMC at 8.1 s)."""

import numpy as np
import pytest

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.plants import mujoco as mj
from sbr_codegen.runtime.scenario import case_path, load
from sbr_codegen.runtime.sensors import sensor_set

PATH = case_path(1).parent / "robot_sensors.toml"


@pytest.fixture(scope="module")
def scenario():
    return load(PATH)


def test_the_scenario_asks_for_every_non_ideality(scenario):
    s, a = scenario.sensors, scenario.actuators
    assert s.sensor_set == "imu_encoders" and s.bias_states
    assert s.gyro_noise_density > 0 and s.accel_noise_density > 0 and s.gyro_bias_std > 0
    assert s.delay == 1 and s.drop_rate > 0 and a.deadband > 0 and a.coulomb_torque > 0
    assert list(scenario.simulation.controllers) == ["ESMC", "SMC", "LQR", "ELQR"]


@pytest.mark.parametrize("model", [
    "paper", pytest.param("mujoco", marks=pytest.mark.skipif(
        mj.missing() is not None, reason="the mujoco extra"))])
def test_every_controller_runs_on_the_robots_sensors(scenario, model):
    sc = scenario.with_changes(model=model)
    enc = np.array([k == "encoder" for k in sensor_set("imu_encoders").kinds])
    for c in sc.simulation.controllers:
        r = sim.simulate(sc, c)
        for a in (r.x, r.u, r.estimate, r.xhat, r.z):
            assert np.isfinite(a).all(), (model, c)
        assert not r.z_valid[0].any()  # one period of delay: nothing has arrived yet
        n = len(r.u)
        late_or_lost = (~r.z_valid).sum()
        assert r.skipped == late_or_lost > r.z.shape[1]  # the delay and some lost ones
        assert late_or_lost < 0.01 * n * r.z.shape[1]  # drop_rate 0.001 and one late row
        assert np.array_equal(r.z[:, enc], np.rint(r.z[:, enc]))  # whole counts
        if model == "paper" and c in ("ESMC", "SMC"):
            assert r.fell_at is None, c
