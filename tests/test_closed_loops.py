"""The three closed-loop implementations behind one signature, ``run(sc, controller) -> Run``:

- ``compiled``: the product, one call into ``runtime/csrc/rollout.c`` per run;
- ``per_step``: a Python loop over the same generated functions (checks the C wiring);
- ``numpy``: plain NumPy + ``sympy.lambdify``, sharing no generated code (checks the math).

Each reference must reproduce the compiled run (same fall step, same samples) to its
tolerance, on the paper's cases and with noise, saturation and a disturbance on.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from sbr_codegen.baselines import numpy_loop as numpy_loop_module
from sbr_codegen.baselines import per_step
from sbr_codegen.baselines.numpy_loop import closed_loop, main, us_per_step
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.claims import PAIR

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
    """Every input away from its default: noise, clip, a pulse, the EKF's Q and R."""
    return sc.with_changes(noise_std=[1e-7] * 6, saturation=True, v_max=4.0,
                           disturbance_f_dp=20.0, disturbance_start=0.2,
                           disturbance_duration=0.1, R=np.eye(6) * 1e-12,
                           Q=np.diag([1e-12] * 6 + [1e-1, 1e-4]))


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
    for controller in PAIR:
        fast = sim.simulate(sc, controller)
        _assert_same_run(loops[impl](sc, controller), fast, TOLERANCE[impl])
        wheels = np.c_[fast.u[:, 0] + fast.u[:, 1], fast.u[:, 0] - fast.u[:, 1]] / 2
        if controller == "SMC":  # K_theta = 50: the clip is active (9.8 V at t = 0)
            assert np.abs(wheels).max() == pytest.approx(4.0)
        assert np.abs(wheels).max() <= 4.0 + 1e-12


@pytest.mark.parametrize("impl", sorted(TOLERANCE))
def test_reference_with_several_substeps(loops, impl):
    """Four RK4 substeps of the plant and two of the EKF prediction per period (the
    defaults are one each): every loop splits the period the same way."""
    sc = load_case(1).with_changes(duration=1.0, substeps=4, ekf_substeps=2)
    fast = sim.simulate(sc, "ESMC")
    _assert_same_run(loops[impl](sc, "ESMC"), fast, TOLERANCE[impl])
    one = sim.simulate(sc.with_changes(substeps=1, ekf_substeps=1), "ESMC")
    assert 0 < np.abs(fast.x - one.x).max() < 1e-9  # a finer step, the same run


@pytest.mark.parametrize("impl", sorted(TOLERANCE))
def test_reference_with_friction_in_the_plant(loops, impl):
    """The robot has motor friction (K_f, zero at nominal); the controller and the EKF
    assume none. The same run in every loop, and one that friction changes."""
    sc = load_case(1).with_changes(duration=2.0)
    p_plant = sc.plant_params()
    p_plant[g.PARAM_NAMES.index("K_f")] = 0.2
    fast = sim.simulate(sc, "ESMC", p_plant=p_plant)
    _assert_same_run(loops[impl](sc, "ESMC", p_plant=p_plant), fast, TOLERANCE[impl])
    assert np.abs(fast.x[:, 3] - sim.simulate(sc, "ESMC").x[:, 3]).max() > 1e-4


@pytest.mark.parametrize("impl", sorted(TOLERANCE))
def test_reference_with_a_full_measurement_covariance(loops, impl):
    """R with off-diagonal terms (correlated sensor errors): the rollout runs the batch
    update, not the channel-by-channel one of a diagonal R (which would ignore the
    correlations), as both references do; the correlations change the estimates."""
    sc = load_case(1).with_changes(duration=2.0)
    std = np.sqrt(np.array([1e-10, 1e-8, 1e-10, 1e-8, 1e-10, 1e-8]))
    corr = np.full((6, 6), 0.6) + 0.4 * np.eye(6)
    full = sc.with_changes(R=corr * np.outer(std, std))
    fast = sim.simulate(full, "ESMC")
    _assert_same_run(loops[impl](full, "ESMC"), fast, TOLERANCE[impl])
    diagonal = sim.simulate(full.with_changes(R=np.diag(std**2)), "ESMC")
    assert np.abs(fast.estimate - diagonal.estimate).max() > 1e-3


@pytest.mark.parametrize("case", range(1, 8))
def test_per_step_reference_on_every_case_over_2_s(loops, case):
    sc = load_case(case).with_changes(duration=2.0)
    for controller in PAIR:
        _assert_same_run(loops["per_step"](sc, controller), sim.simulate(sc, controller),
                         TOLERANCE["per_step"])


def test_timing_helper_and_main(numpy_loop, monkeypatch, capsys):
    """The best of three runs per step: on a clock on which the three runs of 50 steps take
    5, 3 and 4 s, 3 s / 50 = 60,000 us."""
    ticks = iter([0.0, 5.0, 10.0, 13.0, 20.0, 24.0])
    clock = SimpleNamespace(perf_counter=lambda: next(ticks))
    monkeypatch.setattr(numpy_loop_module, "time", clock)
    assert us_per_step(load_case(1), "ESMC", steps=50, loop=numpy_loop) == pytest.approx(6e4)
    monkeypatch.undo()
    with pytest.raises(RuntimeError, match="fell at its first step"):
        falling = load_case(1).with_changes(theta_p=1.57, theta_p_dot=5.0)  # past pi/2 in 1 ms
        us_per_step(falling, "ESMC", steps=5, loop=numpy_loop)
    assert main(["--steps", "20"]) == 0
    assert "us/step" in capsys.readouterr().out
