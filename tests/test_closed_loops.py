"""The three closed-loop implementations behind one signature, ``run(sc, controller) -> Run``:

- ``compiled``: the product, one call into ``runtime/csrc/rollout.c`` per run;
- ``per_step``: a Python loop over the same generated functions (checks the C wiring);
- ``numpy``: plain NumPy + ``sympy.lambdify``, sharing no generated code (checks the math).

Each reference must reproduce the compiled run (same fall step, same samples) to its
tolerance, on the paper's cases and with noise, saturation and a disturbance on.
"""

import numpy as np
import pytest

from sbr_codegen.baselines import per_step
from sbr_codegen.baselines.numpy_loop import closed_loop, main, us_per_step
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import CONTROLLERS, load_case

#: reference -> relative tolerance per signal (scale max(1, max |compiled|) per column).
TOLERANCE = {"per_step": 1e-12, "numpy": 1e-9}


@pytest.fixture(scope="module")
def numpy_loop():
    return closed_loop()


@pytest.fixture(scope="module")
def loops(numpy_loop):
    return {"per_step": per_step.run, "numpy": numpy_loop.run}


def _assert_same_run(ref: sim.Run, fast: sim.Run, tol: float) -> None:
    assert ref.controller == fast.controller
    assert ref.fell_at == fast.fell_at
    np.testing.assert_array_equal(ref.t, fast.t)
    for name in ("x", "u", "S", "estimate", "ref"):
        a, b = getattr(fast, name), getattr(ref, name)
        assert a.shape == b.shape, name
        assert np.isfinite(b).all(), name
        if a.size:
            err = np.abs(a - b).max(axis=0)
            scale = np.maximum(1.0, np.abs(a).max(axis=0))
            assert (err <= tol * scale).all(), f"{name}: relative error {err / scale}"


def _realistic(sc):
    return sc.with_changes(noise_std=[1e-7] * 6, saturation=True, v_max=4.0,
                           disturbance_f_dp=20.0, disturbance_start=0.2,
                           disturbance_duration=0.1)


SHARED = [(1, "ESMC", 5.0), (1, "SMC", 5.0), (5, "ESMC", 5.0)]


@pytest.mark.parametrize("impl", sorted(TOLERANCE))
@pytest.mark.parametrize("case,controller,duration", SHARED)
def test_reference_reproduces_the_compiled_run(loops, impl, case, controller, duration):
    sc = load_case(case).with_changes(duration=duration)
    fast = sim.simulate(sc, controller)
    _assert_same_run(loops[impl](sc, controller), fast, TOLERANCE[impl])
    assert fast.fell_at is None  # case 1's SMC falls only at ~6.9 s
    assert fast.x.shape == (5001, 6) and fast.u.shape == (5000, 2)


@pytest.mark.parametrize("impl", sorted(TOLERANCE))
def test_reference_falls_at_the_same_step(loops, impl):
    """Case 1's SMC falls at ~6.9 s: same step, same trajectory up to it."""
    sc = load_case(1).with_changes(duration=8.0)
    fast = sim.simulate(sc, "SMC")
    assert fast.fell_at is not None and 5.0 < fast.fell_at < 8.0
    _assert_same_run(loops[impl](sc, "SMC"), fast, TOLERANCE[impl])
    assert np.isfinite(fast.x).all()
    # A batch run of the same configuration reports the same fall step.
    (s,) = sim.simulate_batch([sim.prepare(sc, "SMC")], 1)
    assert s["fell"] == 1.0 and (s["steps_done"] + 1) * 1e-3 == pytest.approx(fast.fell_at)


@pytest.mark.parametrize("impl", sorted(TOLERANCE))
def test_reference_with_noise_saturation_and_disturbance(loops, impl):
    sc = _realistic(load_case(4).with_changes(duration=1.0))
    for controller in CONTROLLERS:
        fast = sim.simulate(sc, controller)
        _assert_same_run(loops[impl](sc, controller), fast, TOLERANCE[impl])
        wheels = np.c_[fast.u[:, 0] + fast.u[:, 1], fast.u[:, 0] - fast.u[:, 1]] / 2
        if controller == "SMC":  # K_theta = 50: the clip is active (9.8 V at t = 0)
            assert np.abs(wheels).max() == pytest.approx(4.0)
        assert np.abs(wheels).max() <= 4.0 + 1e-12


@pytest.mark.parametrize("case", range(1, 8))
def test_per_step_reference_on_every_case_over_2_s(loops, case):
    sc = load_case(case).with_changes(duration=2.0)
    for controller in CONTROLLERS:
        _assert_same_run(loops["per_step"](sc, controller), sim.simulate(sc, controller),
                         TOLERANCE["per_step"])


def test_timing_helper_and_main(numpy_loop, capsys):
    sc = load_case(1)
    us = us_per_step(sc, "ESMC", steps=50, loop=numpy_loop)
    assert 0 < us < 1e5
    assert main(["--steps", "20"]) == 0
    assert "us/step" in capsys.readouterr().out
