"""Every None a metric can be has its reason, in words a reader of summary.json can act on,
and the helpers behind the paper's rows behave at their edges as their docstrings say.

Constructed signals with known answers (no simulation): the metrics are pure functions.
"""

import warnings

import numpy as np
import pytest

from sbr_codegen.runtime import comparison as c
from sbr_codegen.runtime import metrics as m

RUN_KEYS = ["fell", "fell_at", "max_abs_theta_after_skip", "settling_time",
            "steady_state_error", "x_wm_end", "max_abs_x_wm_dot", "max_delta_tracking_error",
            "v_theta_initial", "max_abs_v_theta", "rms_v_theta", "chattering"]


def _run(n: int, theta: float | np.ndarray = 0.0, v: float | np.ndarray = 1.0):
    t = np.arange(n) * 0.1
    x = np.zeros((n, 6))
    x[:, m.THETA_P] = theta
    return t, x, np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy(), np.zeros(n)


def _reasons(res: dict) -> dict:
    why = res.pop("null_reasons")
    assert set(why) == {k for k, v in res.items() if v is None}, "a None without its reason"
    return why


def test_an_upright_settled_run_has_no_none_but_fell_at():
    res = m.run_metrics(*_run(20), None, settle_band=0.01, skip=1.0)
    assert list(res) == [*RUN_KEYS, "null_reasons"]
    assert _reasons(res) == {"fell_at": "the run did not fall"}


def test_a_run_that_fell_says_so_for_settling_and_steady_state():
    res = m.run_metrics(*_run(5), 0.5, settle_band=0.01, skip=1.0)
    assert res["fell"] is True and res["fell_at"] == 0.5
    assert _reasons(res) == {
        "max_abs_theta_after_skip": "no sample at t >= skip = 1 s",
        "settling_time": "the run fell (it has no settled or steady state)",
        "steady_state_error": "the run fell (it has no settled or steady state)"}


def test_ending_outside_the_band_names_the_band():
    res = m.run_metrics(*_run(20, theta=0.5), None, settle_band=0.025, skip=0.0)
    assert res["max_abs_theta_after_skip"] == 0.5 and res["steady_state_error"] == 0.5
    assert _reasons(res) == {"fell_at": "the run did not fall",
                             "settling_time": "theta_P is outside the band 0.025 rad at the end"}


def test_a_run_with_no_sample_has_every_metric_none_with_its_reason():
    res = m.run_metrics(*_run(0), 0.001, settle_band=0.01)
    assert list(res) == [*RUN_KEYS, "null_reasons"]
    assert res["fell"] is True and res["fell_at"] == 0.001
    why = _reasons(res)
    assert set(why) == set(RUN_KEYS) - {"fell", "fell_at"}
    assert set(why.values()) == {"no completed period (the run fell during its first)"}


def test_overflowing_metrics_are_none_without_a_warning():
    """A run of huge samples: squares and differences overflow a double; the metric is
    None ("not a finite number"), and NumPy's overflow warning is not shown to the user."""
    v = np.array([1e308, -1e308, 1e308])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = m.run_metrics(*_run(3, v=v), None, settle_band=0.01, skip=0.0)
        rows = c.comparison_rows({"t": np.arange(3) * 0.1, "x": np.full((3, 6), 1e308),
                                  "v_theta": v},
                                 {"t": np.arange(3) * 0.1, "x": np.full((3, 6), -1e308),
                                  "v_theta": -v})
        infinite = {"t": np.arange(3) * 0.1, "x": np.full((3, 6), np.inf), "v_theta": v}
        same_inf = c.comparison_rows(infinite, infinite)  # inf - inf: invalid, not a warning
        ekf = m.ekf_metrics(np.arange(3) * 0.1, np.array([np.inf, 1.0, np.inf]), np.inf)
        ekf_over = m.ekf_metrics(np.arange(3) * 0.1, np.array([1e308, 1.0, 1e308]), -1e308)
        t, x, v3, d = _run(3)
        x[:, m.DELTA], d[:] = np.inf, np.inf  # inf - inf in the tracking error: invalid
        tracking = m.run_metrics(t, x, v3, d, None, settle_band=0.01, skip=0.0)
    assert ekf_over["final_error"] is None  # 1e308 - (-1e308) overflows
    assert tracking["max_delta_tracking_error"] is None
    assert same_inf["max_theta_p_difference"] is None
    assert ekf["final_error"] is None and ekf["null_reasons"]["final_error"] == m.OVERFLOW
    assert res["rms_v_theta"] == pytest.approx(1e308)  # computed without squaring 1e308
    assert res["chattering"] is None
    assert _reasons(res)["chattering"] == "not a finite number (overflows a double)"
    why = rows.pop("null_reasons")
    assert set(why) == set(rows) and set(why.values()) == {m.OVERFLOW}


@pytest.mark.parametrize("v,rms", [([0.5, -0.5], 0.5), ([0.3, 0.4], 0.125 ** 0.5),
                                   ([0.0, 0.0], 0.0), ([3.0, 4.0], 12.5 ** 0.5)])
def test_rms_of_small_and_zero_signals(v, rms):
    res = m.run_metrics(*_run(2, v=np.array(v)), None, settle_band=1.0, skip=0.0)
    assert res["rms_v_theta"] == pytest.approx(rms, rel=1e-15, abs=0.0)


def test_x_is_taken_as_rows_of_six_states():
    t, x, v, d = _run(4, theta=0.2)
    res = m.run_metrics(t, x.ravel(), v, d, None, settle_band=0.5, skip=0.0)
    assert res["max_abs_theta_after_skip"] == 0.2 and res["settling_time"] == 0.0


EKF_KEYS = ["time_within_4pct", "time_within_1pct", "overshoot_pct", "overshoot_pct_of_truth",
            "final_error", "final_error_pct"]


def test_ekf_keys_and_no_reason_when_everything_is_computed():
    t = np.arange(5) * 0.1
    res = m.ekf_metrics(t, np.array([50.0, 90.0, 110.0, 100.5, 100.0]), 100.0)
    assert list(res) == [*EKF_KEYS, "null_reasons"] and _reasons(res) == {}
    assert res["overshoot_pct"] == pytest.approx(20.0)  # 10 past the truth / 50 initial
    assert res["overshoot_pct_of_truth"] == pytest.approx(10.0)


def test_ekf_reasons_when_the_estimate_never_settles():
    t = np.arange(3) * 0.1
    why = _reasons(m.ekf_metrics(t, np.array([50.0, 60.0, 70.0]), 100.0,
                                 tolerances=(0.04, 0.005)))
    assert why == {
        "time_within_4pct": "the estimate does not stay within 4 % of the truth until the end",
        "time_within_0.5pct":
            "the estimate does not stay within 0.5 % of the truth until the end"}


def test_ekf_reasons_at_a_zero_truth():
    t = np.arange(3) * 0.1
    res = m.ekf_metrics(t, np.array([2.0, 1.0, 1.0]), 0.0)
    assert res["time_within_4pct"] is None and res["final_error"] == 1.0
    assert res["overshoot_pct"] == 0.0  # never below the truth
    assert _reasons(res) == {
        "time_within_4pct":
            "the estimate does not stay within 4 % of its initial error until the end",
        "time_within_1pct":
            "the estimate does not stay within 1 % of its initial error until the end",
        "overshoot_pct_of_truth": "the truth is 0", "final_error_pct": "the truth is 0"}


def test_ekf_reasons_when_the_estimate_starts_at_the_truth():
    t = np.arange(3) * 0.1
    res = m.ekf_metrics(t, np.array([100.0, 101.0, 100.0]), 100.0)
    starts = "the estimate starts at the truth (no side to overshoot to)"
    assert _reasons(res) == {"overshoot_pct": starts, "overshoot_pct_of_truth": starts}


@pytest.mark.parametrize("n", [0])
def test_ekf_with_no_estimate(n):
    res = m.ekf_metrics(np.zeros(n), np.zeros(n), 80.0)
    assert list(res) == [*EKF_KEYS, "null_reasons"]
    assert _reasons(res) == dict.fromkeys(EKF_KEYS, "no estimate")


def test_ekf_of_a_single_sample():
    res = m.ekf_metrics(np.zeros(1), np.array([90.0]), 100.0)
    assert res["final_error"] == -10.0 and res["overshoot_pct"] == 0.0


SUMMARY = {"steps_done": 10.0, "last_outside_band": 3.0, "max_abs_v_theta": 4.0,
           "max_abs_theta_after_skip": 0.02, "x_wm_end": 0.5}


def _summary(fell_at=None, skip=0.5, **s):
    return m.summary_metrics({**SUMMARY, **s}, fell_at, Ts=0.1, settle_band=0.01, skip=skip)


def test_summary_of_an_upright_run():
    res = _summary()
    assert list(res) == [*RUN_KEYS, "null_reasons"]
    assert (res["fell"], res["fell_at"], res["settling_time"]) == (False, None, 0.4)
    assert (res["max_abs_theta_after_skip"], res["x_wm_end"], res["max_abs_v_theta"]) == \
        (0.02, 0.5, 4.0)
    why = _reasons(res)
    only = "a summary-only run keeps no time series"
    assert why == {"fell_at": "the run did not fall", **dict.fromkeys(
        ["steady_state_error", "max_abs_x_wm_dot", "max_delta_tracking_error",
         "v_theta_initial", "rms_v_theta", "chattering"], only)}


def test_summary_of_a_run_that_fell_or_ends_outside_the_band():
    res = _summary(fell_at=1.0)
    assert res["fell"] is True and res["settling_time"] is None
    assert _reasons(res)["settling_time"] == "the run fell (it has no settled or steady state)"
    outside = _summary(last_outside_band=10.0)  # the final state is outside
    assert outside["settling_time"] is None
    assert _reasons(outside)["settling_time"] == "theta_P is outside the band 0.01 rad at the end"
    assert _summary(last_outside_band=9.0)["settling_time"] == pytest.approx(1.0)


def test_summary_sees_skip_from_the_last_period_it_saw():
    """Ten periods done: the states before periods 0..9 were seen, the last at 0.9 s (a
    run that fell saw the state it fell from too, at 1.0 s)."""
    assert _summary(skip=0.9)["max_abs_theta_after_skip"] == 0.02
    late = _summary(skip=0.95)
    assert late["max_abs_theta_after_skip"] is None
    assert _reasons(late)["max_abs_theta_after_skip"] == "no sample at t >= skip = 0.95 s"
    assert _summary(fell_at=1.0, skip=1.0)["max_abs_theta_after_skip"] == 0.02


def test_summary_with_no_period_done():
    res = _summary(fell_at=0.0, steps_done=0.0, skip=0.0)
    assert res["max_abs_v_theta"] is None
    assert _reasons(res)["max_abs_v_theta"] == \
        "no completed period (the run fell during its first)"


def test_held_value_is_the_sample_of_the_current_period():
    t = np.arange(4) * 0.1 + 2.0  # starts at 2 s
    u = np.array([1.0, 2.0, 3.0, 4.0])
    assert c.held_value_at(t, u, 2.0) == 1.0
    assert c.held_value_at(t, u, 2.0 + 0.3) == 4.0  # 0.3 / 0.1 rounds below 3: still 3
    assert c.held_value_at(t, u, 2.25) == 3.0
    assert c.held_value_at(t, u, 2.4 - 1e-6) == 4.0
    assert c.held_value_at(t, u, 2.4 + 1e-6) is None
    assert c.held_value_at(t, u, 1.99) is None
    assert c.held_value_at(t[:2], u[:1], 2.05) == 1.0  # one voltage, two samples
    assert c.held_value_at(t[:1], u[:1], 2.0) is None  # one sample: no step to hold over
    assert c.held_value_at(t[:2], u[:0], 2.0) is None


def test_difference_is_none_when_either_run_has_no_voltage_then():
    t = np.arange(3) * 0.1
    a = {"t": t, "x": np.zeros((3, 6)), "v_theta": np.array([1.0, 2.0, 3.0])}
    b = {"t": t, "x": np.zeros((3, 6)), "v_theta": np.array([1.0, 2.0])}
    assert c.v_theta_difference_at(a, b, 0.15) == 0.0
    assert c.v_theta_difference_at(a, dict(b, v_theta=np.array([1.0, 2.5])), 0.15) == 0.5
    assert c.v_theta_difference_at(a, b, 0.25) is None  # a holds 3 V, b has no voltage
    with pytest.raises(ValueError, match="not sampled on the same time grid"):
        c.v_theta_difference_at(a, dict(b, t=t * 2), 0.0)
    huge = dict(a, v_theta=np.array([1e308] * 3))
    assert c.v_theta_difference_at(huge, dict(a, v_theta=np.array([-1e308] * 3)), 0.0) is None


def test_fraction_at_of_a_single_sample_run():
    assert m.estimate_fraction_at(np.zeros(1), np.array([40.0]), 80.0, 0.0) == 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow is None, without NumPy's warning
        assert m.estimate_fraction_at(np.zeros(1), np.array([1e308]), 1e-10, 0.0) is None
    assert m.estimate_fraction_at(np.zeros(0), np.zeros(0), 80.0, 0.0) is None


@pytest.mark.parametrize("v,gap,end", [
    ([0, 1, 2, 3, 4, 5], 3, 0.1),                  # no oscillation: the second sample
    ([0, 1, 0, 1, 0, 1, 2, 3, 4, 5, 6], 3, 0.5),   # extrema at 1..4, then a ramp
    ([0, 1, 1, 1, 0, 0, 0, 1, 2], 3, 0.1),         # flat stretches are not extrema
    ([0, 2, 2, 2, 0, 1, 2, 3, 4], 3, 0.1),
    ([0, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6], 3, 0.5),   # extrema 3 apart: one oscillation
    ([0, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5], 4, 0.6),   # extrema 4 apart: one oscillation ...
    ([0, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5], 3, 0.2),   # ... unless gap < 4
    ([0, 1, 0, 1, 0, 1, 0, 1, 0], 3, 0.8),         # oscillates to the end: the last sample
    ([0, 1, 0, 1, 0, -1, -2, -3], 3, 0.4),         # four extrema (an even count)
])
def test_oscillation_end_on_constructed_signals(v, gap, end):
    t = np.arange(len(v)) * 0.1
    assert m.oscillation_end(t, np.array(v, dtype=float), gap) == pytest.approx(end)


def test_oscillation_end_default_gap_is_three_samples():
    v = np.array([0, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5], dtype=float)  # extrema 4 apart
    assert m.oscillation_end(np.arange(11) * 0.1, v) == pytest.approx(0.2)


@pytest.mark.parametrize("theta,rate,under", [
    ([0.1, 0.0, -0.05, 0.0], 0.0, 0.05),   # tilted forward, goes 0.05 backward
    ([-0.1, 0.0, 0.02], 0.0, 0.02),
    ([0.1, 0.05, 0.0], 0.0, 0.0),           # never crosses
    ([0.0, 0.01, -0.03], 1.0, 0.03),        # upright, pushed forward: the side is the rate's
    ([0.0, -0.01, 0.04], -1.0, 0.04),
    ([0.0, 0.01, -0.03], 0.0, 0.0),         # upright and at rest: no side
])
def test_undershoot_on_constructed_signals(theta, rate, under):
    assert m.undershoot(np.array(theta), rate) == pytest.approx(under)
