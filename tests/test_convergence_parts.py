"""The parts of the substep convergence study (``studies/convergence.py``) on constructed
runs, where every error is known, and the study's table on two short cases."""

import json

import numpy as np
import pytest

from sbr_codegen.bench import convergence as cv
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case


def _run(x: np.ndarray, est: np.ndarray, fell_at=None) -> sim.Run:
    n = len(x)
    return sim.Run("ESMC", np.arange(n) * 1e-3, x, np.zeros((n - 1, 2)),
                   np.zeros((n - 1, 2)), est, np.zeros((n - 1, 6)), fell_at)


def test_errors_are_over_the_common_samples_relative_to_the_nominal_rider():
    """The reference runs one sample longer; the run's last common sample is compared."""
    ref_x = 0.1 * np.arange(30.0).reshape(5, 6)  # a reference that changes at every sample
    x = ref_x[:4].copy()
    x[:, 0] += [0.0, 3e-9, -5e-9, 2e-9]  # theta_p: largest error 5e-9, 2e-9 at the end
    x[3, 4] += 7e-9                      # delta: the largest state error at the end
    ref_est = np.tile([80.0, 1.8], (5, 1))
    est = ref_est[:4].copy()
    est[3] += [8e-8, -3.6e-9]  # 1e-9 of 80 kg, 2e-9 of 1.8 m
    e = cv.run_errors(_run(x, est, fell_at=0.004), _run(ref_x, ref_est))
    # the errors ride on a non-zero reference: exact up to the rounding of x = ref + error
    # (1e-16 of x ~ 3 in 7e-9), far below what any wrong sample or sign would change
    assert e["theta_p_error_end"] == pytest.approx(2e-9, rel=1e-6)
    assert e["theta_p_error_max"] == pytest.approx(5e-9, rel=1e-6)
    assert e["state_error_end"] == pytest.approx(7e-9, rel=1e-6)
    assert e["M_R_hat_error_end"] == pytest.approx(1e-9, rel=1e-9)
    assert e["L_r_hat_error_end"] == pytest.approx(2e-9, rel=1e-6)
    assert e["same_fall"] is False and e["fell_at"] is None  # the reference's fall time


@pytest.mark.parametrize("change,ok", [
    ({}, True),
    ({"same_fall": False}, False),
    ({"theta_p_error_max": cv.TOLERANCE_THETA_P}, True),          # on the tolerance: passes
    ({"theta_p_error_max": cv.TOLERANCE_THETA_P * 1.01}, False),
    ({"M_R_hat_error_end": cv.TOLERANCE_ESTIMATE}, True),
    ({"M_R_hat_error_end": cv.TOLERANCE_ESTIMATE * 1.01}, False),
    ({"L_r_hat_error_end": cv.TOLERANCE_ESTIMATE * 1.01}, False),
])
def test_within_tolerance(change, ok):
    row = {"same_fall": True, "theta_p_error_max": 0.0, "M_R_hat_error_end": 0.0,
           "L_r_hat_error_end": 0.0, **change}
    assert cv.within_tolerance(row) is ok


def test_the_worst_row_takes_each_error_largest_and_passes_only_if_all_do():
    keys = cv.ERROR_KEYS
    a = {**dict.fromkeys(keys, 0.0), "same_fall": True}
    b = {**dict(zip(keys, (1e-10, 2e-10, 3e-10, 4e-10, 5e-10), strict=True)), "same_fall": True}
    worst = cv._worst([a, b])
    assert [worst[k] for k in keys] == [1e-10, 2e-10, 3e-10, 4e-10, 5e-10]
    assert worst["same_fall"] is True and worst["within_tolerance"] is True
    worst = cv._worst([a, {**b, "same_fall": False}])
    assert worst["same_fall"] is False and worst["within_tolerance"] is False


def test_the_table_of_two_short_cases():
    """Cases 1 and 4 over 20 ms, counts 1 and 2: one row per setting, case, controller and
    count, each against the 64-substep reference; strict JSON."""
    scenarios = [load_case(n).with_changes(duration=0.02) for n in (1, 4)]
    res = cv.convergence_study(scenarios, counts=(1, 2), n_threads=1)
    json.dumps(res, allow_nan=False)
    assert res["reference_substeps"] == 64 and res["counts"] == [1, 2]
    assert res["tolerance"] == {"theta_p_rad": 1e-9, "estimate_of_nominal": 1e-9}
    rows = res["rows"]
    assert len(rows) == 2 * 2 * 2 * 2
    assert {(r["setting"], r["case"], r["controller"], r["substeps"]) for r in rows} == {
        (s, c, k, n) for s in cv.SETTINGS for c in (1, 4) for k in ("ESMC", "SMC")
        for n in (1, 2)}
    assert all(r["duration"] == 0.02 and r["fell_at"] is None for r in rows)
    assert {r["scenario"] for r in rows} == {s.name for s in scenarios}
    for s in cv.SETTINGS:
        assert res["worst"][s].keys() == {"1", "2"}
        passing = [n for n in (1, 2) if res["worst"][s][str(n)]["within_tolerance"]]
        assert res["smallest_within_tolerance"][s] == (passing[0] if passing else None)


def test_default_study_is_over_the_seven_cases(monkeypatch):
    """Without scenarios the study runs cases 1-7 (here shortened to one period each)."""
    loaded = []

    def short_case(n):
        loaded.append(n)
        return load_case(n).with_changes(duration=1e-3)

    monkeypatch.setattr(cv, "load_case", short_case)
    res = cv.convergence_study(counts=(1,), n_threads=1)
    assert loaded == [1, 2, 3, 4, 5, 6, 7]
    assert sorted({r["case"] for r in res["rows"]}) == loaded


def test_no_count_within_tolerance_is_none():
    """At Ts = 20 ms one RK4 step per period is far from 64 (errors >> 1e-9 rad)."""
    sc = load_case(1).with_changes(Ts=0.02, duration=0.2)
    res = cv.convergence_study([sc], counts=(1,), n_threads=1)
    assert res["smallest_within_tolerance"] == {"substeps": None, "ekf_substeps": None}
