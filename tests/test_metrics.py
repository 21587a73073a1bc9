"""`sbr_codegen.metrics`: exact known answers on synthetic signals."""

import math

import numpy as np
import pytest

from sbr_codegen.runtime import comparison as c
from sbr_codegen.runtime import metrics as m


def grid(duration: float, ts: float) -> np.ndarray:
    return np.arange(round(duration / ts) + 1) * ts


def states(t, theta=None, x_wm=None, x_wm_dot=None, delta=None) -> np.ndarray:
    x = np.zeros((t.size, 6))
    for col, sig in ((0, theta), (2, x_wm), (3, x_wm_dot), (4, delta)):
        if sig is not None:
            x[:, col] = sig
    return x


def bisect(f, lo: float, hi: float) -> float:
    """Root of f on [lo, hi] (sign change), independent of the code under test."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def no_nan(d: dict) -> None:
    for k, v in d.items():
        assert not (isinstance(v, float) and math.isnan(v)), k


# ---------------------------------------------------------------- settling_time


@pytest.mark.parametrize("tau, band, ts", [(0.5, 0.02, 1e-3), (2.0, 0.05, 1e-2), (0.1, 1e-3, 1e-4)])
def test_first_order_step_settles_at_tau_ln_inverse_band(tau, band, ts):
    t = grid(10 * tau, ts)
    st = m.settling_time(t, np.exp(-t / tau), band)
    exact = tau * math.log(1 / band)
    assert st is not None and 0.0 <= st - exact < ts


def test_signal_leaving_the_band_at_the_end_never_settles():
    t = grid(5.0, 1e-2)
    y = np.exp(-t)
    y[-1] = 0.5
    assert m.settling_time(t, y, 0.02) is None
    assert m.settling_time(t, np.exp(t - 5.0), 0.02) is None  # grows out of the band


def test_settling_time_edge_cases():
    t = grid(1.0, 0.1)
    assert m.settling_time(t, np.zeros_like(t), 0.01) == 0.0  # in band throughout
    assert m.settling_time(t, np.full_like(t, 0.01), 0.01) == 0.0  # band edge inclusive
    y = np.zeros_like(t)
    y[3] = np.nan  # non-finite counts as outside
    assert m.settling_time(t, y, 0.01) == pytest.approx(0.4)
    y[3], y[7] = 0.0, -0.2  # |y| is what counts, not y
    assert m.settling_time(t, y, 0.1) == pytest.approx(0.8)
    assert m.settling_time(np.array([]), np.array([]), 0.1) is None


# ---------------------------------------------------------------- run_metrics


def square_wave(t: np.ndarray, amp: float, half_period_samples: int) -> np.ndarray:
    k = np.arange(t.size)
    return np.where((k // half_period_samples) % 2 == 0, amp, -amp)


def test_chattering_of_square_wave_is_4_amp_freq():
    ts, amp, freq = 1e-3, 2.0, 5.0  # half period 0.1 s = 100 samples
    t = grid(2.0, ts)
    v = square_wave(t, amp, 100)
    r = m.run_metrics(t, states(t), v, np.zeros_like(t), None, settle_band=0.01)
    assert r["chattering"] == pytest.approx(4 * amp * freq, rel=1e-12)
    assert r["rms_v_theta"] == pytest.approx(amp, rel=1e-12)  # RMS of +-A is A
    assert r["max_abs_v_theta"] == amp


def test_rms_of_sine_is_amp_over_sqrt2_within_discretisation_bound():
    amp, freq, ts = 3.0, 1.37, 1e-3  # not a whole number of periods
    t = grid(40.0, ts)
    w = 2 * math.pi * freq
    v = amp * np.sin(w * t)
    r = m.run_metrics(t, states(t), v, np.zeros_like(t), None, settle_band=0.01)
    # mean(sin^2) = 1/2 - mean(cos 2wt)/2 and |sum_k cos(2 w k ts)| <= 1/|sin(w ts)|, so
    # |ms - A^2/2| <= A^2 / (2 N |sin w ts|); and |sqrt(a) - sqrt(b)| <= |a - b| / sqrt(b).
    bound = amp**2 / (2 * t.size * abs(math.sin(w * ts))) / (amp / math.sqrt(2))
    assert bound < 0.01
    assert abs(r["rms_v_theta"] - amp / math.sqrt(2)) <= bound
    assert abs(2 * amp / math.pi - amp / math.sqrt(2)) > 10 * bound  # mean|v| would fail


def test_run_metrics_known_answers():
    ts, skip, band = 1e-2, 1.0, 1e-3
    t = grid(10.0, ts)
    theta = 0.1 * np.exp(-t)
    x_wm_dot = 0.5 + 0.0 * t
    x_wm_dot[200] = -0.7
    x = states(t, theta=theta, x_wm=0.5 * t, x_wm_dot=x_wm_dot, delta=0.1 * (1 - np.exp(-t)))
    v = 0.5 - 3.0 * np.exp(-t)
    r = m.run_metrics(t, x, v, np.full_like(t, 0.1), None, settle_band=band, skip=skip)
    assert r["fell"] is False and r["fell_at"] is None
    assert r["max_abs_theta_after_skip"] == pytest.approx(0.1 * math.exp(-1.0), rel=1e-9)
    assert 0.0 <= r["settling_time"] - math.log(0.1 / band) < ts
    # mean of 0.1 e^-t over the last 10 % [9, 10]; sample mean vs integral differs ~ ts/2
    sse = 0.1 * (math.exp(-9) - math.exp(-10))
    assert r["steady_state_error"] == pytest.approx(sse, rel=1e-2)
    assert r["x_wm_end"] == pytest.approx(5.0)
    assert r["max_abs_x_wm_dot"] == pytest.approx(0.7)
    assert r["max_delta_tracking_error"] == pytest.approx(0.1)
    assert r["v_theta_initial"] == pytest.approx(-2.5)
    assert r["max_abs_v_theta"] == pytest.approx(2.5)
    assert r["rms_v_theta"] == pytest.approx(math.sqrt(np.mean(v**2)))
    assert r["chattering"] == pytest.approx(3.0 * (1 - math.exp(-10)) / 10.0)  # monotone
    assert set(r) == {
        "fell", "fell_at", "max_abs_theta_after_skip", "settling_time", "steady_state_error",
        "x_wm_end", "max_abs_x_wm_dot", "max_delta_tracking_error", "v_theta_initial",
        "max_abs_v_theta", "rms_v_theta", "chattering", "null_reasons",
    }
    assert r["null_reasons"] == {"fell_at": "the run did not fall"}


def test_fallen_run_has_no_settling_time_and_fell_true():
    ts = 1e-3
    t_fall = math.log((math.pi / 2) / 0.01) / 8.0  # 0.01 e^{8t} reaches pi/2 at ~0.63 s
    t = grid(10.0, ts)
    t = t[: int(np.searchsorted(t, t_fall)) + 1]  # arrays end at the fall
    theta = 0.01 * np.exp(8 * t)
    x = states(t, theta=theta)
    for band in (0.01, 10.0):  # 10 rad: "in band" throughout, but it fell
        r = m.run_metrics(t, x, np.ones_like(t), np.zeros_like(t), float(t[-1]),
                          settle_band=band)
        assert r["fell"] is True and r["fell_at"] == pytest.approx(t[-1])
        assert r["settling_time"] is None and r["steady_state_error"] is None
        assert r["max_abs_theta_after_skip"] is None  # fell before skip = 1 s
        no_nan(r)
    r = m.run_metrics(t, x, np.ones_like(t), np.zeros_like(t), float(t[-1]),
                      settle_band=0.01, skip=0.5)
    assert r["max_abs_theta_after_skip"] == pytest.approx(theta[-1])


def test_zero_and_single_sample_runs_give_no_nan():
    t = grid(5.0, 1e-2)
    r = m.run_metrics(t, states(t), np.zeros_like(t), np.zeros_like(t), None, settle_band=0.0)
    no_nan(r)
    assert r["settling_time"] == 0.0 and r["chattering"] == 0.0 and r["rms_v_theta"] == 0.0
    one = np.array([0.0])
    r = m.run_metrics(one, states(one), np.array([1.0]), one, None, settle_band=0.1)
    no_nan(r)
    assert r["chattering"] == 0.0 and r["steady_state_error"] == 0.0


# ---------------------------------------------------------------- ekf_metrics


def damped_crossing(t, truth, e0, a=2.0):
    """truth + e0 e^{-a t}(1 - a t): crosses once at 1/a, peak past truth at 2/a of size
    |e0| e^{-2}, then decays monotonically."""
    return truth + e0 * np.exp(-a * t) * (1 - a * t)


@pytest.mark.parametrize("truth, start", [(3.0, 1.8), (200.0, 80.0), (0.0, 80.0)])
def test_ekf_crossing_times_and_overshoot(truth, start):
    ts = 1e-3
    t = grid(20.0, ts)
    e0 = start - truth
    r = m.ekf_metrics(t, damped_crossing(t, truth, e0), truth)
    no_nan(r)
    assert r["overshoot_pct"] == pytest.approx(100 * math.exp(-2), rel=1e-5)
    scale = abs(truth) if truth else abs(e0)
    for tol, key in ((0.04, "time_within_4pct"), (0.01, "time_within_1pct")):
        band = tol * scale

        def excess(s, band=band):
            return abs(e0) * math.exp(-2 * s) * (2 * s - 1) - band

        assert excess(1.0) > 0  # the peak (t = 1) is outside the band
        exact = bisect(excess, 1.0, 20.0)
        assert 0.0 <= r[key] - exact < ts
    final = e0 * math.exp(-40.0) * (1 - 40.0)
    assert r["final_error"] == pytest.approx(final, rel=1e-9)
    if truth:
        assert r["overshoot_pct_of_truth"] == pytest.approx(
            100 * abs(e0) * math.exp(-2) / truth, rel=1e-5)
        assert r["final_error_pct"] == pytest.approx(100 * final / truth, rel=1e-9)
    else:
        assert r["overshoot_pct_of_truth"] is None and r["final_error_pct"] is None


def test_ekf_monotone_approach_has_zero_overshoot_and_custom_tolerance_keys():
    t = grid(10.0, 1e-3)
    r = m.ekf_metrics(t, 200.0 - 120.0 * np.exp(-t), 200.0, tolerances=(0.1, 0.005))
    assert r["overshoot_pct"] == 0.0 and r["overshoot_pct_of_truth"] == 0.0
    assert 0.0 <= r["time_within_10pct"] - math.log(120.0 / 20.0) < 1e-3
    assert 0.0 <= r["time_within_0.5pct"] - math.log(120.0 / 1.0) < 1e-3
    short = m.ekf_metrics(t[:100], 200.0 - 120.0 * np.exp(-t[:100]), 200.0)
    assert short["time_within_4pct"] is None  # never gets there


def test_ekf_constant_signals_give_no_nan():
    t = grid(1.0, 1e-2)
    for truth in (0.0, 3.0):
        r = m.ekf_metrics(t, np.full_like(t, truth), truth)
        no_nan(r)
        assert r["time_within_4pct"] == 0.0 and r["final_error"] == 0.0
        assert r["overshoot_pct"] is None  # starts at the truth: no side to overshoot to
    r = m.ekf_metrics(t, np.full_like(t, 80.0), 0.0)  # stuck estimate, truth 0
    no_nan(r)
    assert r["overshoot_pct"] == 0.0 and r["time_within_1pct"] is None


def test_estimate_fraction_at():
    tau = 0.5 / math.log(15.0)  # 200 - 120 e^{-t/tau} is 96 % of 200 at 0.5 s
    t = grid(5.0, 1e-3)
    est = 200.0 - 120.0 * np.exp(-t / tau)
    assert m.estimate_fraction_at(t, est, 200.0, 0.5) == pytest.approx(0.96, rel=1e-12)
    mid = 0.5 * (est[500] + est[501]) / 200.0  # linear interpolation between samples
    assert m.estimate_fraction_at(t, est, 200.0, 0.5005) == pytest.approx(mid, rel=1e-12)
    assert m.estimate_fraction_at(t, est, 0.0, 0.5) is None
    assert m.estimate_fraction_at(t, est, 200.0, 6.0) is None


# ---------------------------------------------------------------- comparison_rows


def pair(duration: float = 60.0, ts: float = 1e-2):
    t = grid(duration, ts)
    base = 0.001 * np.sin(t)
    e = states(t, theta=base, x_wm=0.1 * t, x_wm_dot=0.1 + 0 * t, delta=0.1 * np.sin(t))
    s = states(
        t,
        theta=base - 0.0005 * np.exp(-((t - 2.0) ** 2)),
        x_wm=0.1 * t + 6.2 * t / 60.0 + 10.0 * np.exp(-((t - 45.0) ** 2)),  # not the max
        x_wm_dot=0.1 - 0.18 * np.sin(math.pi * t / 60.0),
        delta=0.1 * np.sin(t) + 0.012 * t * np.exp(1.0 - t),
    )
    ve, vs = np.full_like(t, 0.8), np.full_like(t, 9.8)
    return {"t": t, "x": e, "v_theta": ve}, {"t": t, "x": s, "v_theta": vs}


def test_comparison_rows_known_differences():
    esmc, smc = pair()
    rows = c.comparison_rows(esmc, smc)
    assert list(rows) == [k for k, _, _ in c.COMPARISON_ROWS] + ["null_reasons"]
    assert rows["max_theta_p_difference"] == pytest.approx(0.0005)
    assert rows["max_delta_difference"] == pytest.approx(0.012)
    assert rows["x_wm_difference_at_end"] == pytest.approx(6.2)
    assert rows["max_x_wm_dot_difference"] == pytest.approx(0.18)
    assert rows["initial_v_theta_difference"] == pytest.approx(9.0)
    assert c.comparison_rows(smc, esmc) == rows  # symmetric


def test_comparison_rows_common_span_when_one_run_fell():
    esmc, smc = pair()
    n = 3001  # SMC fell at 30 s
    smc = {k: v[:n] for k, v in smc.items()}
    esmc["x"][n:, :] = 1e3  # anything after the common span must be ignored
    rows = c.comparison_rows(esmc, smc)
    assert rows["x_wm_difference_at_end"] == pytest.approx(6.2 * 30.0 / 60.0)
    assert rows["max_x_wm_dot_difference"] == pytest.approx(0.18)
    assert rows["max_theta_p_difference"] == pytest.approx(0.0005)


def test_comparison_rows_rejects_different_grids_and_identical_runs_give_zero():
    esmc, smc = pair(duration=1.0)
    with pytest.raises(ValueError):
        c.comparison_rows(esmc, dict(smc, t=smc["t"] * 1.01))
    rows = c.comparison_rows(esmc, esmc)
    assert rows.pop("null_reasons") == {} and all(v == 0.0 for v in rows.values())


def test_v_theta_difference_at():
    esmc, smc = pair(duration=1.0)
    smc["v_theta"] = 9.8 - 650.0 * esmc["t"]  # 9 V apart at 0, 2.5 V apart at 0.01 s
    assert c.v_theta_difference_at(esmc, smc, 0.01) == pytest.approx(2.5)
    # the voltage is held over each 0.01 s step: at 0.015 s the one applied since 0.01 s
    assert c.v_theta_difference_at(esmc, smc, 0.015) == pytest.approx(2.5)
    assert c.v_theta_difference_at(esmc, smc, 0.02) == pytest.approx(4.0)
    assert c.v_theta_difference_at(esmc, smc, 2.0) is None


def test_oscillation_end_and_undershoot():
    t = np.arange(20) * 0.001
    v = np.r_[9.8, [(-0.5) ** k for k in range(1, 8)], np.linspace(-0.01, -0.02, 12)]
    assert m.oscillation_end(t, v) == pytest.approx(t[7])  # the last extremum is sample 6
    assert m.oscillation_end(t, np.linspace(9.8, 0.0, 20)) == pytest.approx(t[1])
    assert m.undershoot(np.array([1e-4, 0.0, -3e-5, 0.0]), 0.0) == pytest.approx(3e-5)
    assert m.undershoot(np.array([0.0, 2e-5, -1e-5]), -1.0) == pytest.approx(2e-5)
    assert m.undershoot(np.array([1e-4, 5e-5, 0.0]), 0.0) == 0.0
