"""Edges of `runtime/metrics.py` that tests/test_metrics.py leaves open (found by mutation
testing): a time grid that does not start at 0, runs shorter than a second, the ends of
the interpolation span, one-sample and unequal runs, the documented defaults."""

import numpy as np
import pytest

from sbr_codegen.runtime import comparison as c
from sbr_codegen.runtime import metrics as m


def _states(n, theta=0.0):
    x = np.zeros((n, 6))
    x[:, 0] = theta
    return x


def test_default_skip_is_one_second():
    t = np.arange(301) * 1e-2  # 3 s
    theta = np.where(t < 1.0, 0.5, 0.01)
    theta[150] = 0.02  # the largest value after the first second, at 1.5 s
    r = m.run_metrics(t, _states(301, theta), np.zeros(301), np.zeros(301), None,
                      settle_band=0.1)
    assert r["max_abs_theta_after_skip"] == 0.02


@pytest.mark.parametrize("t0", [0.0, 10.0])
def test_rates_and_tail_on_a_grid_that_does_not_start_at_zero(t0):
    """Chattering is per second of the run and the tail its last 10 %, wherever it starts."""
    t = t0 + np.arange(201) * 1e-2  # 2 s
    v = np.where((np.arange(201) // 10) % 2 == 0, 1.0, -1.0)  # 5 Hz square wave, 1 V
    theta = np.where(t >= t0 + 1.8, 0.3, 0.0)
    r = m.run_metrics(t, _states(201, theta), v, np.zeros(201), None, settle_band=1.0,
                      skip=t0)
    reversals = np.count_nonzero(np.diff(v))  # of 2 V each, over 2 s
    assert r["chattering"] == pytest.approx(2.0 * reversals / 2.0, rel=1e-12)
    assert r["steady_state_error"] == pytest.approx(0.3, rel=1e-12)  # exactly the tail


def test_chattering_of_a_run_shorter_than_a_second():
    t = np.arange(51) * 1e-2  # 0.5 s
    v = np.where(np.arange(51) % 2 == 0, 1.0, -1.0)  # 50 reversals of 2 V
    r = m.run_metrics(t, _states(51), v, np.zeros(51), None, settle_band=1.0)
    assert r["chattering"] == pytest.approx(2.0 * 50 / 0.5, rel=1e-12)


@pytest.mark.parametrize("e0", [1.0, -1.0, 2.0])
def test_overshoot_for_any_initial_error(e0):
    """A start 1 (or 2) above or below the truth that overshoots by a quarter of it."""
    t = np.arange(5) * 0.1
    est = 10.0 + e0 * np.array([1.0, 0.5, -0.25, 0.1, 0.05])
    r = m.ekf_metrics(t, est, 10.0)
    assert r["overshoot_pct"] == pytest.approx(25.0, rel=1e-12)
    assert r["overshoot_pct_of_truth"] == pytest.approx(100 * 0.25 * abs(e0) / 10.0, rel=1e-12)
    assert r["final_error"] == pytest.approx(0.05 * e0, rel=1e-12)
    assert r["final_error_pct"] == pytest.approx(0.5 * e0, rel=1e-12)


def test_fraction_and_difference_at_the_ends_of_the_span():
    t = np.arange(11) * 0.1
    est = 100.0 + 10.0 * t
    assert m.estimate_fraction_at(t, est, 200.0, 0.0) == pytest.approx(0.5)
    assert m.estimate_fraction_at(t, est, 200.0, 1.0) == pytest.approx(0.55)
    assert m.estimate_fraction_at(t, est, 200.0, 0.95) == pytest.approx(0.5475)
    assert m.estimate_fraction_at(t, est, 200.0, 0.05) == pytest.approx(0.5025)
    assert m.estimate_fraction_at(t, est, 200.0, -1e-9) is None
    assert m.estimate_fraction_at(t, est, 200.0, 1.0 + 1e-9) is None
    # only a zero truth has no fraction: a truth of 1 (kg, m) gives the estimate itself,
    # a negative one its signed ratio
    assert m.estimate_fraction_at(t, est, 1.0, 0.5) == pytest.approx(105.0, rel=1e-12)
    assert m.estimate_fraction_at(t, est, -210.0, 0.5) == pytest.approx(-0.5, rel=1e-12)
    run = {"t": t, "x": _states(11), "v_theta": 10.0 * t}
    other = {"t": t, "x": _states(11), "v_theta": np.zeros(11)}
    # the voltage is held over each period: u[k] on [t_k, t_k+1), never interpolated
    for when, diff in ((0.0, 0.0), (1.0, 10.0), (0.95, 9.0), (0.05, 0.0), (0.1, 1.0),
                       (1.1 - 1e-6, 10.0)):
        assert c.v_theta_difference_at(run, other, when) == pytest.approx(diff)
    assert c.v_theta_difference_at(run, other, 1.1 + 1e-6) is None
    assert c.v_theta_difference_at(run, other, -1e-6) is None


def test_difference_at_uses_the_common_span_of_unequal_runs():
    t = np.arange(11) * 0.1
    long = {"t": t, "x": _states(11), "v_theta": 10.0 * t}
    short = {k: v[:6] for k, v in long.items()}  # fell at 0.5 s
    short["v_theta"] = np.zeros(6)
    assert c.v_theta_difference_at(long, short, 0.5) == pytest.approx(5.0)
    assert c.v_theta_difference_at(long, short, 0.6) is None


def test_one_sample_runs_compare_and_empty_runs_have_no_rows():
    one = {"t": np.zeros(1), "x": _states(1, 0.2), "v_theta": np.array([3.0])}
    other = {"t": np.zeros(1), "x": _states(1), "v_theta": np.array([1.0])}
    rows = c.comparison_rows(one, other)
    assert rows["max_theta_p_difference"] == pytest.approx(0.2)
    assert rows["initial_v_theta_difference"] == pytest.approx(2.0)
    empty = {"t": np.zeros(0), "x": _states(0), "v_theta": np.zeros(0)}
    rows = c.comparison_rows(empty, other)  # a run that fell in its first period
    reasons = rows.pop("null_reasons")
    assert set(rows) == set(reasons) and all(v is None for v in rows.values())
    assert set(reasons.values()) == {c.NO_COMMON}


def test_initial_voltage_difference_is_at_the_first_sample():
    t = np.arange(3) * 0.1
    a = {"t": t, "x": _states(3), "v_theta": np.array([1.0, 5.0, 5.0])}
    b = {"t": t, "x": _states(3), "v_theta": np.array([4.0, 4.0, 4.0])}
    assert c.comparison_rows(a, b)["initial_v_theta_difference"] == 3.0
    assert c.comparison_rows(b, a)["initial_v_theta_difference"] == 3.0


@pytest.mark.parametrize("offset", [5e-9, 1e-6])
def test_time_grids_must_agree_to_a_nanosecond(offset):
    """At t = 60 s a relative tolerance would let 1 us pass; the check is absolute."""
    t = 60.0 + np.arange(3) * 0.1
    a = {"t": t, "x": _states(3), "v_theta": np.zeros(3)}
    b = dict(a, t=t + offset)
    with pytest.raises(ValueError, match="^ESMC and SMC runs are not sampled on the same time"):
        c.comparison_rows(a, b)
    c.comparison_rows(a, dict(a, t=t + 5e-10))  # rounding-level differences are fine
