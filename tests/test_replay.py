"""Replay (issue 23): logs written by the simulated robot, replayed, and what comes back.

Independent paths: the EKF of the closed loop (rollout.c, inside the simulation) against the
EKF over the log (replay.c, from the log's text alone); the fitted constants against the
ones the simulated plant had; the whiteness test against a model known to be wrong.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sbr_codegen.cli import main
from sbr_codegen.runtime import logfile, sim
from sbr_codegen.runtime.manifest import PARAM_NAMES, STATE_NAMES
from sbr_codegen.runtime.replay import ekf_pass
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies import identify
from sbr_codegen.studies import replay as replay_study
from sbr_codegen.studies.replay import replay


def _logged(sc, controller="ESMC", p_plant=None, tmp_path: Path | None = None):
    """A run, its log through the CSV text (written and read back), and the run."""
    run = sim.simulate(sc, controller, p_plant)
    text = logfile.rows_text(*logfile.recorded(run, sc), sc.sensors.sensor_set)
    path = (tmp_path or Path("/tmp")) / "log.csv"
    path.write_text(text)
    return logfile.read(path, sc), run


def test_replay_is_the_loops_own_ekf(tmp_path):
    sc = load_case(1).with_changes(None, duration=5.0, sensor_set="imu_encoders", drop_rate=0.01)
    log, run = _logged(sc, tmp_path=tmp_path)
    assert (~log.valid).sum() > 0  # lost readings are empty cells, skipped as in the loop
    ps = ekf_pass(log, sc)
    assert ps.rows == len(run.u)
    # The same filter on the same numbers; the only difference is dt = t[k+1] - t[k] from
    # the log's times, which differs from Ts by rounding (1e-16 relative a step): 1e-9 of
    # each entry's range bounds it with room.
    scale = np.abs(run.xhat).max(axis=0) + 1e-12
    assert np.max(np.abs(ps.xa - run.xhat) / scale) < 1e-9
    assert np.array_equal(ps.used, run.z_valid)


def test_whitened_innovations_use_only_the_readings_that_arrived(tmp_path):
    """Each row's whitened innovation e = L^-1 nu over its used channels (L L^T = S there):
    e.e is the innovation's squared Mahalanobis length nu_u^T S_u^-1 nu_u, computed here
    by a solve on the used block alone, and e is 0 on a lost channel. 1e-10 relative: two
    factorisations of the same 6 x 6 (at most) block agree to rounding times its
    condition number."""
    sc = load_case(1).with_changes(None, duration=2.0, sensor_set="imu_encoders",
                                   drop_rate=0.02)
    ps = ekf_pass(_logged(sc, tmp_path=tmp_path)[0], sc)
    e, used = ps.whitened(), ps.used[:ps.rows]
    partial = np.flatnonzero(used.any(axis=1) & ~used.all(axis=1))
    assert len(partial) > 10 and np.isfinite(e).all() and not e[~used].any()
    for k in partial:
        u = used[k]
        nu, S = ps.innovation[k, u], ps.S[k][np.ix_(u, u)]
        assert e[k] @ e[k] == pytest.approx(nu @ np.linalg.solve(S, nu), rel=1e-10)


def test_round_trip_recovers_the_rider_within_its_band(tmp_path):
    sc = load_case(1).with_changes(None, duration=30.0)  # 200 kg, 3 m; full state
    r = replay(_logged(sc, tmp_path=tmp_path)[0], sc)
    truth = (sc.rider.M_R, sc.rider.L_r)
    for i, n in enumerate(("M_R", "L_r")):
        k = r.ekf.names.index(n)
        assert abs(r.ekf.xa[-1, k] - truth[i]) <= 2 * np.sqrt(r.ekf.var[-1, k]), n
    # With the robot's sensors the EKF is still converging on L_r after 30 s; the batch
    # fit over the same log recovers both within its 2-sigma band.
    sc = sc.with_changes(None, sensor_set="imu_encoders")
    log, _ = _logged(sc, tmp_path=tmp_path)
    f = identify.fit(log, sc.with_changes(None, M_R=80.0, L_r=1.8), ["M_R", "L_r"])
    info = f.information
    assert np.all(np.abs(info.values - truth) <= 2 * info.se), (info.values, info.se)
    assert info.identified("M_R") and info.identified("L_r")


def test_mujoco_log_replays_the_loops_own_ekf(tmp_path):
    pytest.importorskip("mujoco")
    sc = load_case(5).with_changes(None, duration=10.0, model="mujoco", M_R=80.0, L_r=1.8,
                                   sensor_set="imu_encoders")
    log, run = _logged(sc, tmp_path=tmp_path)
    assert run.fell_at is None
    ps = ekf_pass(log, sc)
    scale = np.abs(run.xhat).max(axis=0) + 1e-12
    assert np.max(np.abs(ps.xa - run.xhat) / scale) < 1e-9  # as above
    k = ps.names.index("M_R")  # the mass within its band; L_r is biased on MuJoCo by the
    # paper's pitch inertia (the audit: it counts the rider twice), so not asserted
    assert abs(ps.xa[-1, k] - 80.0) <= 2 * np.sqrt(ps.var[-1, k])


def test_rest_log_reports_L_r_not_identifiable(tmp_path):
    sc = load_case(1).with_changes(None, duration=5.0, delta_amplitude=0.0,
                                   **{n: 0.0 for n in STATE_NAMES})
    r = replay(_logged(sc, tmp_path=tmp_path)[0], sc)
    assert not r.information.identified("L_r")
    assert any("stands still" in a and "L_r" in a and "pitch manoeuvre" in a for a in r.advice)
    # the same rider in motion (case 1's initial lean and yaw reference) is identified
    moving = replay(_logged(load_case(1).with_changes(None, duration=5.0),
                            tmp_path=tmp_path)[0], sc)
    assert moving.information.identified("L_r") and not moving.advice


def test_fit_recovers_K_m_and_J_v_perturbed_20_percent(tmp_path):
    sc = load_case(5).with_changes(None, duration=8.0, sensor_set="imu_encoders")  # no rider
    p = sc.plant_params()
    truth = {"K_m": 1.2 * p[PARAM_NAMES.index("K_m")], "J_v": 1.2 * p[PARAM_NAMES.index("J_v")]}
    for n, v in truth.items():
        p[PARAM_NAMES.index(n)] = v
    log, run = _logged(sc, "LQR", p, tmp_path)
    assert run.fell_at is None
    f = identify.fit(log, sc, list(truth))
    info = f.information
    for i, n in enumerate(info.names):
        assert abs(info.values[i] - truth[n]) <= 3 * info.se[i], (n, info.values[i], info.se[i])
        assert info.se[i] < 0.05 * truth[n]  # and determined: the check is not vacuous
        assert abs(f.start[i] - truth[n]) > 10 * info.se[i]  # it moved from the robot's
    # One pass (residuals and their generated Jacobian) per evaluation of least_squares, at
    # most MAX_ITERATIONS and the final one: central differences would take 2 n + 1 each.
    assert f.converged and f.passes <= identify.PASSES


def test_whiteness_rejects_a_wrong_model(tmp_path):
    sc = load_case(1).with_changes(None, duration=5.0, sensor_set="imu_encoders")
    log, _ = _logged(sc, tmp_path=tmp_path)
    good = {c.name: c for c in replay(log, sc).whiteness}
    for n in ("gyro_pitch", "accel_x", "accel_z"):  # the IMU's noise is white by design
        # 5,000 samples: the mean of e^2 (chi-square, 1 dof) has a std of sqrt(2/5000) =
        # 0.02; 0.1 is 5 of them
        assert good[n].white and abs(good[n].mean_square - 1) < 0.1, good[n]
    # a wheel radius 1.5 x the robot's: the pitch gyro's innovations coloured, the
    # encoders' and the yaw gyro's far larger than their noise says
    wrong = {c.name: c for c in replay(log, sc.with_robot(None, R=0.3)).whiteness}
    assert not wrong["gyro_pitch"].white
    assert min(wrong[n].mean_square for n in ("gyro_yaw", "encoder_left")) > 10


def test_cli_round_trip_and_overlay(tmp_path, capsys):
    log = tmp_path / "log.csv"
    assert main(["simulate", "--case", "1", "--duration", "2", "--sensors", "imu_encoders",
                 "--controllers", "ESMC", "--out", str(tmp_path / "sim"), "--log-out",
                 str(log)]) == 0
    capsys.readouterr()
    out = tmp_path / "rep"
    assert main(["replay", str(log), "--fit", "K_m", "--out", str(out), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["log"]["rows"] == 2000 and j["information"]["names"] == ["K_m"]
    for f in ("replay.md", "replay.json", "identified.toml", "estimates.png", "channels.png"):
        assert (out / f).is_file()
    ov = out / "identified.toml"
    assert "K_m = " in ov.read_text()
    assert main(["simulate", "--case", "1", "--duration", "0.5", "--defaults", str(ov),
                 "--summary-only", "--out", str(tmp_path / "again")]) == 0
    assert main(["export", "--out", str(tmp_path / "fw"), "--defaults", str(ov)]) == 0


HEADER = "t,v_theta,v_delta,theta_p,theta_p_dot,x_wm,x_wm_dot,delta,delta_dot"
ROW = "0.0,0,0,0,0,0,0,0,0"


@pytest.mark.parametrize(("text", "args", "says"), [
    ("", (), "empty"),
    ("v_theta,t,v_delta,theta_p,theta_p_dot,x_wm,x_wm_dot,delta,delta_dot\n", (),
     "first column must be t"),
    (HEADER.replace(",delta_dot", "") + "\n0,0,0,0,0,0,0,0\n", (), "missing column delta_dot"),
    (HEADER + ",speed\n" + ROW + ",0\n0.001,0,0,0,0,0,0,0,0,0\n", (), "unknown column speed"),
    (HEADER + "\n" + ROW + "\n0.001,0,0,0,0,0,0,0\n", (), "row 3 has 8 cells"),
    (HEADER + "\n" + ROW + "\n0.0,0,0,0,0,0,0,0,0\n", (), "row 3, column t"),
    (HEADER + "\n" + ROW + "\n0.001,0,abc,0,0,0,0,0,0\n", (), "row 3, column v_delta"),
    (HEADER + "\n" + ROW + "\n0.001,0,0,0,inf,0,0,0,0\n", (), "row 3, column theta_p_dot"),
    (HEADER + "\n" + ROW + "\n0.001,,0,0,0,0,0,0,0\n", (), "row 3, column v_theta: empty"),
    (HEADER + "\n" + ROW + "\n", (), "at least two"),
    (HEADER + "\n" + ROW + "\n0.001,0,0,0,0,0,0,0,0\n", ("--fit", "K_x"), "'K_x'"),
    (HEADER + "\n" + ROW + "\n0.001,0,0,0,0,0,0,0,0\n", ("--sensors", "imu_encoders"),
     "missing columns gyro_pitch"),
])
def test_every_refusal_is_one_line_exit_2_nothing_written(tmp_path, capsys, text, args, says):
    log = tmp_path / "log.csv"
    log.write_text(text)
    out = tmp_path / "out"
    assert main(["replay", str(log), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err
    assert not out.exists() and sorted(tmp_path.iterdir()) == [log]


def test_a_log_beyond_the_limits_is_refused_before_parsing(tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text(HEADER + "\n" + "\n".join(f"{k * 1e-3!r},x,0,0,0,0,0,0,0"
                                             for k in range(50)) + "\n")
    ov = tmp_path / "small.toml"
    ov.write_text("[limits]\nmax_steps_per_run = 10\n")
    assert main(["replay", str(log), "--defaults", str(ov), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "max_steps_per_run" in err and "column" not in err  # the size, not the bad cell


def test_log_out_refusals(tmp_path, capsys):
    assert main(["simulate", "--case", "1", "--summary-only", "--log-out",
                 str(tmp_path / "l.csv"), "--out", str(tmp_path / "o")]) == 2
    assert main(["simulate", "--case", "1", "--log-out", str(tmp_path), "--out",
                 str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.count("\n") == 2
    assert sorted(tmp_path.iterdir()) == []


def test_advice_names_each_manoeuvre_once_with_its_constants_in_agreement():
    """One sentence per manoeuvre: a turn for M_R and K_m (the yaw row), a pitch manoeuvre
    for L_r and J_v, the verb and pronoun agreeing with one constant or two."""
    from types import SimpleNamespace

    sc = load_case(1)
    moving = {"theta_p_dot": 1.0}
    info = SimpleNamespace(names=("M_R", "L_r", "K_m", "J_v"), identified=lambda n: False)
    assert replay_study.advice(sc, info, moving) == (
        "this log does not excite them: M_R and K_m are not identifiable; a turn (steps of "
        "v_delta: left, then right) would make them so",
        "this log does not excite them: L_r and J_v are not identifiable; a pitch manoeuvre "
        "(steps of v_theta: forward, then back) would make them so")
    one = SimpleNamespace(names=("M_R", "L_r"), identified=lambda n: n == "L_r")
    assert replay_study.advice(sc, one, moving) == (
        "this log does not excite them: M_R is not identifiable; a turn (steps of v_delta: "
        "left, then right) would make it so",)


def test_a_channel_with_too_few_readings_is_reported_without_a_test():
    """A channel with LAGS + 1 readings or fewer: its mean square, Q = 0 and p = 1 (no
    Ljung-Box test over so few); none at all: mean square 0."""
    from sbr_codegen.studies.replay import LAGS, whiteness

    e = np.zeros((LAGS + 5, 2))
    e[:3, 0] = [1.0, -2.0, 3.0]
    used = np.zeros_like(e, dtype=bool)
    used[:3, 0] = True
    few, none = whiteness(["a", "b"], e, used)
    def fields(c):
        return c.name, c.used, c.mean_square, c.ljung_box, c.p_value

    assert fields(few) == ("a", 3, 14.0 / 3, 0.0, 1.0)
    assert fields(none) == ("b", 0, 0.0, 0.0, 1.0)
