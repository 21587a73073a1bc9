"""The batch fit's Jacobian (issue 23): the generated forward sensitivities of the EKF's
steps (codegen/replay_functions.py, carried along the log by replay.c's
sbr_replay_tangent) against central differences of the replay (replay.c's sbr_replay, its
innovations whitened in NumPy): two independent paths to the same derivative, on both
sensor sets, with lost readings and with and without the gyros' bias states.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sbr_codegen.runtime import logfile, sim
from sbr_codegen.runtime.manifest import ESTIMATED_NAMES, PARAM_NAMES
from sbr_codegen.runtime.replay import ekf_pass, tangent_pass
from sbr_codegen.runtime.scenario import load_case

#: The relative step of the central differences (and twice it, for their own error).
STEP = 1e-5
#: Constants the fit may ask for: the rider (held in xa), the motor, the inertia, the
#: wheel (read by the encoders' h) and the IMU's height (read by the accelerometer's h).
NAMES = ("M_R", "L_r", "K_m", "J_v", "R", "h_imu")


def _log(tmp_path: Path, sensors: str, bias_states: bool, lost: float):
    """A 3 s log of case 1 (3,000 rows) with a share ``lost`` of its readings lost."""
    sc = load_case(1).with_changes(None, duration=3.0, sensor_set=sensors)
    if sensors != "full_state":  # the full state is read exactly: no [sensors] settings
        sc = sc.with_changes(None, bias_states=bias_states, drop_rate=lost)
    run = sim.simulate(sc, "ESMC")
    path = tmp_path / "log.csv"
    path.write_text(logfile.rows_text(*logfile.recorded(run, sc), sensors))
    log = logfile.read(path, sc)
    if sensors == "full_state":  # lost cells of the log itself: the row is skipped whole
        z = log.z.copy()
        z[np.random.default_rng(7).random(z.shape) < lost / z.shape[1]] = np.nan
        log = dataclasses.replace(log, z=z)
    assert np.isnan(log.z).any()
    return log, sc


@pytest.fixture(params=[("imu_encoders", True, 0.1), ("imu_encoders", False, 0.1),
                        ("full_state", False, 0.2)], ids=lambda c: "-".join(map(str, c)))
def replayed(request, tmp_path):
    """(log, scenario, p, e, de): a log of each kind and the generated pass over it."""
    log, sc = _log(tmp_path, *request.param)
    p = sc.plant_params()
    e, de, rows = tangent_pass(log, sc, p, NAMES)
    assert rows == len(log.t)
    return log, sc, p, e, de


def _whitened(log, sc, p: np.ndarray) -> np.ndarray:
    return ekf_pass(log, sc, p, ESTIMATED_NAMES).whitened()


def test_generated_residuals_are_the_whitened_innovations(replayed):
    log, sc, p, e, _ = replayed
    # The same L^-1 nu, its Cholesky factor and substitution generated (SX) on one side,
    # LAPACK's on the other: the operations differ in order only, so the results differ by
    # rounding, a few hundred ulps of the largest entry (6 channels, S's condition number
    # up to 1e3 on these logs) -- 1e-12 of it.
    ref = _whitened(log, sc, p)
    assert np.max(np.abs(e - ref)) <= 1e-12 * np.abs(ref).max()
    assert np.array_equal(e == 0.0, ref == 0.0)  # skipped readings: 0 on both


def test_generated_jacobian_agrees_with_central_differences(replayed):
    log, sc, p, _, de = replayed
    for j, name in enumerate(NAMES):
        i = PARAM_NAMES.index(name)

        def central(h: float, i: int = i) -> np.ndarray:
            hi, lo = p.copy(), p.copy()
            hi[i] += h
            lo[i] -= h
            return (_whitened(log, sc, hi) - _whitened(log, sc, lo)) / (2 * h)

        h = STEP * p[i]
        cd, cd2 = central(h), central(2 * h)
        # The central difference's own error is its truncation c h^2 plus rounding r / h
        # (the pass's rounding of e, r, over the step); |cd - cd2| measures it: 3 c h^2 +
        # rounding of about the same size, so the exact derivative is within 3 |cd - cd2|
        # of cd (measured: within 0.8-1.0 |cd - cd2| on every column here; the update
        # given dP = 0 instead of its tangent is off by 1e-5 to 1e-1 of the derivative,
        # 3e3 times |cd - cd2| or more).
        err = np.linalg.norm(de[..., j] - cd)
        assert err <= 3 * np.linalg.norm(cd - cd2), (name, err, np.linalg.norm(cd - cd2))
        # every column moves the residuals (h_imu: but for the full state, no IMU)
        moves = bool(np.linalg.norm(de[..., j]) > 0)
        assert moves == (name != "h_imu" or sc.sensors.sensor_set != "full_state"), name
