"""The rules between keys of a scenario (``runtime/scenario.py: _consistent``): a run has
at least one sampling period, and the yaw reference delta_d = A sin(2 pi f t) is sampled
below the Nyquist frequency 1/(2 Ts) with a finite acceleration A (2 pi f)^2. Each is
probed on both sides of its bound, and each refusal is the exact line a user reads."""

import dataclasses
import math
import sys

import pytest

from sbr_codegen.runtime import sensors
from sbr_codegen.runtime.scenario import ScenarioError, consistency, load, load_case
from tests.test_scenario_rules import BASE

#: Ts = 0.25 s puts the Nyquist frequency at exactly 2 Hz (0.5 / 0.25 in binary).
TS = "[simulation]\nTs = 0.25\n"


def _load(tmp_path, extra: str):
    path = tmp_path / "bad.toml"
    path.write_text(BASE + extra)
    return load(path)


def _refusal(tmp_path, extra: str) -> str:
    with pytest.raises(ScenarioError) as err:
        _load(tmp_path, extra)
    return str(err.value)


def test_a_duration_of_one_period_is_one_step(tmp_path):
    assert _load(tmp_path, TS + "duration = 0.25\n").n_steps == 1


def test_a_duration_shorter_than_a_period_is_refused(tmp_path):
    assert _refusal(tmp_path, TS + "duration = 0.125\n") == (
        "bad.toml: simulation.duration = 0.125 s is not allowed with Ts = 0.25 s; "
        "expected at least one sampling period (duration >= Ts)")


def test_the_nyquist_frequency_itself_is_accepted(tmp_path):
    sc = _load(tmp_path, TS + "[reference]\ndelta_amplitude = 0.1\ndelta_frequency = 2.0\n")
    assert sc.reference.delta_frequency == 2.0


def test_a_frequency_above_nyquist_is_refused(tmp_path):
    assert _refusal(tmp_path, TS + "[reference]\ndelta_frequency = 2.5\n") == (
        "bad.toml: reference.delta_frequency = 2.5 Hz is not allowed with Ts = 0.25 s; "
        "expected at most the Nyquist frequency 2 Hz")


# At f = 2 Hz, (2 pi f)^2 = 157.9, so A (2 pi f)^2 passes the largest double (1.797e308)
# between A = 1e306 (1.58e308) and A = 2e306 (3.16e308); the sign of A does not matter.
@pytest.mark.parametrize("amplitude", [1e306, -1e306])
def test_the_largest_finite_acceleration_is_accepted(tmp_path, amplitude):
    sc = _load(tmp_path, TS + f"[reference]\ndelta_amplitude = {amplitude!r}\n"
                              "delta_frequency = 2.0\n")
    assert sc.reference.delta_amplitude == amplitude


@pytest.mark.parametrize("amplitude", [2e306, -2e306])
def test_an_infinite_acceleration_is_refused(tmp_path, amplitude):
    assert _refusal(tmp_path, TS + f"[reference]\ndelta_amplitude = {amplitude!r}\n"
                                   "delta_frequency = 2.0\n") == (
        f"bad.toml: reference.delta_amplitude = {amplitude:g} rad is not allowed at 2 Hz; "
        "expected a yaw reference whose acceleration A (2 pi f)^2 is a finite number")


# signals.reference_signal computes w^2 = (2 pi f)^2 before multiplying by A, so w^2 must be
# finite even for a small amplitude (0 * inf would be NaN): at f = 1.59e153 Hz w^2 is
# 9.98e307, at 3e153 Hz it overflows. Ts = 1e-154 s keeps both below the Nyquist frequency.
@pytest.mark.parametrize("amplitude", [0.0, 0.5, 1.0])
def test_the_squared_frequency_must_be_finite_at_small_amplitudes(tmp_path, amplitude):
    fast = f"[simulation]\nTs = 1e-154\n[reference]\ndelta_amplitude = {amplitude!r}\n"
    assert _load(tmp_path, fast + "delta_frequency = 1.59e153\n").reference \
        .delta_frequency == 1.59e153
    assert _refusal(tmp_path, fast + "delta_frequency = 3e153\n").startswith(
        f"bad.toml: reference.delta_amplitude = {amplitude:g} rad is not allowed at 3e+153 Hz")


def test_with_changes_names_the_scenario_and_the_origin_of_the_changes():
    sc = load_case(1)
    with pytest.raises(ScenarioError) as err:
        sc.with_changes(duration=1e-4)
    assert str(err.value).startswith("case1.toml: simulation.duration = 0.0001 s")
    with pytest.raises(ScenarioError) as err:
        sc.with_changes("--delta-frequency 600", delta_frequency=600.0)
    assert str(err.value).startswith(
        "case1.toml with --delta-frequency 600: reference.delta_frequency = 600 Hz")


# The variance per sample of each sensor setting (runtime/sensing.py's R, P0 and Q entries)
# must be a finite double: 0.5 v^2 / Ts for a noise density, v^2 for the bias' spread,
# v^2 Ts for its walk, where the square itself is the bound (computed first, as sensing's
# walk ** 2 * Ts; Ts < 1 only shrinks it). At Ts = 0.001 s each bound is
# v_max = sqrt(DBL_MAX / factor); 1e-6 either side of it moves v^2 by 2e-6, a million times
# the rounding of the two products.
@pytest.mark.parametrize("key,factor", [
    ("gyro_noise_density", 0.5 / 1e-3), ("accel_noise_density", 0.5 / 1e-3),
    ("gyro_bias_std", 1.0), ("gyro_bias_walk", 1.0)])
def test_a_sensor_setting_is_accepted_up_to_a_finite_variance_per_sample(tmp_path, key,
                                                                         factor):
    v_max = math.sqrt(sys.float_info.max) / math.sqrt(factor)  # DBL_MAX / 1e-3 overflows
    below, above = v_max * (1 - 1e-6), v_max * (1 + 1e-6)
    assert getattr(_load(tmp_path, f"[sensors]\n{key} = {below!r}\n").sensors, key) == below
    assert _refusal(tmp_path, f"[sensors]\n{key} = {above!r}\n").startswith(
        f"bad.toml: sensors.{key} = {above!r} is not allowed with Ts = 0.001 s")


# The friction voltage is r tau / K_m (runtime/sensing.py's friction_volts): with r = 4 ohm
# and K_m = 0.1 N m/A a torque of 1e307 N m makes 4e308 V, beyond the largest double, while
# 4e306 N m makes 1.6e308 V. (At the nominal r = 1 ohm, r tau and tau / r are the same.)
def test_the_friction_voltage_grows_with_the_armature_resistance(tmp_path):
    robot = "[robot]\nr = 4.0\nK_m = 0.1\n[actuators]\ncoulomb_torque = "
    assert _load(tmp_path, robot + "4e306\n").actuators.coulomb_torque == 4e306
    assert _refusal(tmp_path, robot + "1e307\n") == (
        "bad.toml: actuators.coulomb_torque = 1e+307 N m is not allowed; expected a torque "
        "whose voltage r tau / K_m is a finite number")


def test_a_dropped_kind_must_be_one_the_sensor_set_reads(tmp_path, monkeypatch):
    """Every kind of imu_encoders can be dropped; a set without encoders (a stand-in: the
    registry has no such set yet) refuses drop_kind = "encoder" and lists what it reads."""
    imu = sensors.sensor_set("imu_encoders")
    no_encoders = dataclasses.replace(imu, kinds=tuple(
        "gyro" if k == "encoder" else k for k in imu.kinds))
    drop = '[sensors]\nsensor_set = "imu_encoders"\ndrop_kind = "encoder"\n'
    assert _load(tmp_path, drop).sensors.drop_kind == "encoder"
    monkeypatch.setattr(consistency, "sensor_set", lambda name: no_encoders)
    assert _refusal(tmp_path, drop) == (
        "bad.toml: sensors.drop_kind = encoder is not allowed with sensor_set = imu_encoders; "
        "expected one of its kinds: accelerometer, gyro")


def test_the_mujoco_step_must_divide_the_sampling_period(tmp_path):
    pytest.importorskip("mujoco")
    engine = '[simulation]\nmodel = "mujoco"\n[mujoco]\ntimestep = '
    assert _load(tmp_path, engine + "0.00025\n").mujoco.timestep == 0.00025
    assert _refusal(tmp_path, engine + "0.0003\n") == (
        "bad.toml: mujoco.timestep = 0.0003 s is not allowed with Ts = 0.001 s; expected "
        "Ts / timestep a whole number >= 1")


def test_the_inductance_variant_checks_its_substeps_and_the_paper_model_does_not(tmp_path):
    """At L_i = 1e-300 H the currents' time constant L_i / r needs far more RK4 substeps
    than a C int holds; the paper's model (L_i not in it) accepts the same robot."""
    tiny = "[robot]\nL_i = 1e-300\n[simulation]\nmodel = "
    assert "RK4 substeps per period" in _refusal(tmp_path, tiny + '"paper_inductance"\n')
    assert _load(tmp_path, tiny + '"paper"\n').simulation.model == "paper"
