"""The IMU's mounting offset ``theta_offset`` (issue 23): its derivation, its nominal 0 that
changes nothing, the MuJoCo twin's rotated site, and a log's batch fit that recovers it.

tests/golden/imu_offset_zero.txt was rendered by :func:`_outputs` on the tree before the
constant existed (commit b719218, NP one less); the same points now, with theta_offset at
its nominal 0, must print the same numbers (and on the machine it was written on, gave the
same bytes: sha256 of every output equal).
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
import sympy as sp

from sbr_codegen.cli import main
from sbr_codegen.derivation import sensors
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.sensors import imu_encoders as IE
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.plants import mjcf
from sbr_codegen.runtime.plants import mujoco as mj
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.runtime.sensors import sensor_set
from tests import golden

CH = {c.name: c.h for c in IE.sensors().channels}


def _outputs() -> str:
    """Every imu_encoders function's outputs at 16 seeded points (the constants but
    theta_offset perturbed by up to 20 %), one line each in repr digits, and the MJCF."""
    rng = np.random.default_rng(23)
    m, lines = g.model("paper"), []
    for k in range(16):
        p = np.array(g.NOMINAL, float)
        for i, n in enumerate(g.PARAM_NAMES):
            if n != "theta_offset":  # the tree before it had no such row
                p[i] *= 1 + 0.2 * rng.uniform(-1, 1)
        x = rng.uniform(-1, 1, 6) * [0.5, 1, 1, 1, 0.5, 1]
        u, x_dot = rng.uniform(-5, 5, 2), rng.uniform(-3, 3, 6)
        xa = np.r_[x, 80 + 20 * rng.uniform(-1, 1), 1.8 + 0.3 * rng.uniform(-1, 1),
                   rng.uniform(-0.01, 0.01, 2)]
        A = rng.normal(size=(10, 10)) * 0.1
        P = A @ A.T + 1e-3 * np.eye(10)
        r, z = rng.uniform(1e-6, 1e-2, 6), rng.uniform(-1, 1, 6)
        valid = (rng.uniform(size=6) > 0.2).astype(float)
        outs = {"sense": [m.sense_imu_encoders(x, u, p, x_dot)],
                "measure": [m.measure_imu_encoders(xa, u, p)],
                "covariance": [m.innovation_covariance_imu_encoders(xa, P, r, u, p)],
                "update": m.ekf_update_imu_encoders(xa[:8], P[:8, :8], z, r, valid, u, p),
                "update_bias": m.ekf_update_imu_encoders_bias(xa, P, z, r, valid, u, p)}
        for name, values in outs.items():
            flat = np.concatenate([np.ravel(v, order="F") for v in values])
            lines.append(f"{k} {name}: " + " ".join(repr(float(v)) for v in flat))
    lines.append(mjcf.mjcf(np.array(g.NOMINAL), load_case(1).mujoco, sensors=True))
    return "\n".join(lines) + "\n"


def test_nominal_offset_leaves_every_output_unchanged(update_goldens):
    golden.check("imu_offset_zero.txt", _outputs(), update_goldens)


def _rest(expr: sp.Expr) -> sp.Expr:
    """expr at rest: no rates, no accelerations, no biases."""
    return expr.subs({**dict.fromkeys((S.theta_p_dot, S.x_wm_dot, S.delta_dot), 0),
                      **dict.fromkeys(sensors.ACCELERATIONS, 0),
                      IE.b_gyro_pitch: 0, IE.b_gyro_yaw: 0})


def test_the_offset_is_a_pitch_of_the_imus_axes():
    """At rest the accelerometer reads gravity along its axes, which sit at the pitch
    theta_p + theta_offset: the reading with (theta_p, o) is that with (theta_p + o, 0).
    The yaw gyro's axis is at that pitch too, at any motion; the pitch gyro's is the axle,
    which the offset turns about, so it does not read it."""
    o, th = S.theta_offset, S.theta_p
    for name in ("accel_x", "accel_z"):
        tilted = _rest(CH[name]).subs({o: 0, th: th + o}, simultaneous=True)
        assert sp.simplify(_rest(CH[name]) - tilted) == 0, name
    yaw = CH["gyro_yaw"]
    assert sp.simplify(yaw - yaw.subs({o: 0, th: th + o}, simultaneous=True)) == 0
    assert o not in CH["gyro_pitch"].free_symbols
    for name in ("encoder_left", "encoder_right"):
        assert o not in CH[name].free_symbols


@pytest.mark.skipif(mj.missing() is not None, reason="the mujoco extra")
def test_mujoco_imu_site_is_pitched_by_the_offset():
    """The twin with the offset against the twin without, at the same placed states: the
    dynamics are the same (a site has no mass), so its accelerometer reads the other's
    rotated by theta_offset about y, and its gyros the generated h with the offset (the
    angular velocity along the IMU's axes: exact, to rounding)."""
    o = 0.05
    sc = load_case(1).with_changes(model="mujoco", sensor_set="imu_encoders")
    p0 = sc.plant_params()
    p = p0.copy()
    p[g.PARAM_NAMES.index("theta_offset")] = o
    runs = [mj.plant(sc, q) for q in (p0, p)]
    for run in runs:
        run.attach(sensor_set("imu_encoders"))
    s = sensor_set("imu_encoders")
    ax, az = s.channels.index("accel_x"), s.channels.index("accel_z")
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.r_[rng.uniform(-0.3, 0.3), rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5),
                  rng.uniform(-1, 1)]
        u = rng.uniform(-5, 5, 2)
        x_dot = runs[0].derivative(x, u)
        runs[1].derivative(x, u)
        z0, z = runs[0].sense(), runs[1].sense()
        c, sn = np.cos(o), np.sin(o)
        scale = np.abs(z0[[ax, az]]).max()
        # 1e-12 of the reading: the same contact solution in both runs, rotated once
        np.testing.assert_allclose(z[ax], c * z0[ax] - sn * z0[az], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(z[az], sn * z0[ax] + c * z0[az], rtol=0, atol=1e-12 * scale)
        sense = g.model("paper").sense_imu_encoders(runs[1].measure(), u, p, x_dot)
        np.testing.assert_allclose(z[:2], sense[:2], rtol=0, atol=1e-15)  # as at o = 0


def test_replay_fit_recovers_the_offset_from_a_simulated_log(tmp_path, capsys):
    """A robot whose IMU is pitched 0.03 rad (1.7 deg) on its bracket, its log written by
    ``simulate --log-out`` (its own EKF knows the offset: it is the robot's [robot]), then
    replayed by a robot that does not know it: the fit finds it within 3 standard errors."""
    offset = 0.03
    scenario = tmp_path / "tilted.toml"
    case1 = resources.files("sbr_codegen.runtime.scenarios").joinpath("case1.toml")
    scenario.write_text(case1.read_text() + f"\n[robot]\ntheta_offset = {offset}\n")
    log = tmp_path / "log.csv"
    assert main(["simulate", "--scenario", str(scenario), "--duration", "10", "--sensors",
                 "imu_encoders", "--controllers", "ESMC", "--out",
                 str(tmp_path / "sim"), "--log-out", str(log)]) == 0
    capsys.readouterr()
    assert main(["replay", str(log), "--case", "1", "--fit", "theta_offset,M_R,L_r", "--out",
                 str(tmp_path / "rep"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)["information"]
    k = info["names"].index("theta_offset")
    value, se = info["values"][k], info["standard_errors"][k]
    assert abs(value - offset) <= 3 * se, (value, se)
    assert se < 0.1 * offset  # identified: the check is not vacuous
