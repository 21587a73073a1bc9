"""The plain NumPy + lambdify closed loop (speed baseline) agrees with the compiled one."""

import dataclasses

import numpy as np
import pytest

from benchmarks.numpy_baseline import NumpyClosedLoop, main, us_per_step
from sbr_codegen import sim
from sbr_codegen.scenario import load_case

TOL = 1e-9  # relative to each signal's scale, max(1, max |fast|) per column


@pytest.fixture(scope="module")
def loop():
    return NumpyClosedLoop()


def _assert_same_run(base: dict, fast: sim.Run) -> None:
    assert (base["fell_at"] is None) == (fast.fell_at is None)
    assert base["fell_at"] == fast.fell_at
    assert base["x"].shape == fast.x.shape and base["u"].shape == fast.u.shape
    assert base["estimate"].shape == fast.estimate.shape
    np.testing.assert_array_equal(base["t"], fast.t)
    for name, b, f in (("x", base["x"], fast.x), ("u", base["u"], fast.u),
                       ("estimate", base["estimate"], fast.estimate)):
        assert np.isfinite(b).all(), name
        err = np.abs(b - f).max(axis=0)
        scale = np.maximum(1.0, np.abs(f).max(axis=0))
        assert (err <= TOL * scale).all(), f"{name}: relative error {err / scale}"


@pytest.mark.parametrize("case, controller", [(1, "ESMC"), (1, "SMC"), (5, "ESMC")])
def test_baseline_matches_compiled_rollout_over_5_s(loop, case, controller):
    sc = load_case(case).with_changes(duration=5.0)
    base, fast = loop.run(sc, controller), sim.simulate(sc, controller)
    _assert_same_run(base, fast)
    assert base["fell_at"] is None  # case 1's SMC falls only at ~6.9 s
    assert base["x"].shape == (5001, 6) and base["u"].shape == (5000, 2)


def test_baseline_falls_at_the_same_step(loop):
    """Case 1's SMC falls at ~6.9 s: same step, same trajectory up to it."""
    sc = load_case(1).with_changes(duration=8.0)
    base, fast = loop.run(sc, "SMC"), sim.simulate(sc, "SMC")
    assert fast.fell_at is not None and 5.0 < fast.fell_at < 8.0
    _assert_same_run(base, fast)


def test_baseline_matches_with_noise_saturation_and_disturbance(loop):
    sc = load_case(4).with_changes(duration=1.0)
    sc = dataclasses.replace(sc, realism={
        **sc.realism, "noise_std": [1e-7] * 6, "saturation": True, "v_max": 4.0,
        "disturbance_f_dp": 20.0, "disturbance_start": 0.2, "disturbance_duration": 0.1})
    for controller in ("ESMC", "SMC"):
        base, fast = loop.run(sc, controller), sim.simulate(sc, controller)
        _assert_same_run(base, fast)
        wheels = np.c_[fast.u[:, 0] + fast.u[:, 1], fast.u[:, 0] - fast.u[:, 1]] / 2
        if controller == "SMC":  # K_theta = 50: the clip is active (9.8 V at t = 0)
            assert np.abs(wheels).max() == pytest.approx(4.0)
        assert np.abs(wheels).max() <= 4.0 + 1e-12


def test_timing_helper_and_main(loop, capsys):
    sc = load_case(1)
    us = us_per_step(sc, "ESMC", steps=50, loop=loop)
    assert 0 < us < 1e5
    assert main(["--steps", "20"]) == 0
    assert "us/step" in capsys.readouterr().out
