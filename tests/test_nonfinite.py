"""A non-finite value inside a run is a clean fall: the run stops at that step, the
outputs up to it are the unbroken run's, and nothing non-finite reaches them.

The rollout steps the generated plant through its RK4 function pointer (``rk4`` of the
context in ``runtime/plants/generated.py``: ``rk4_step_hoisted``); here it is that step behind a
ctypes callback that starts returning NaN at a chosen call, so the fall detection of
``rollout.c`` is exercised by a real run of :func:`sim.simulate`, not by a copy of its
logic.
"""

import ctypes
import math

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case

_PP = ctypes.POINTER(ctypes.POINTER(ctypes.c_double))
PLANT_FN = ctypes.CFUNCTYPE(ctypes.c_int, _PP, _PP, ctypes.POINTER(g.CASADI_INT),
                            ctypes.POINTER(ctypes.c_double), ctypes.c_int)
BREAK_STEP = 40  # the controller period in which the plant first returns NaN


def _scenario():
    return load_case(4).with_changes(duration=0.2, substeps=4)


def _breaking_plant(first_bad_call: int):
    """The plant's generated step (rk4_step_hoisted), with x_wm_dot = NaN from call number
    ``first_bad_call`` on."""
    real, calls = g.model("paper").hoisted("rk4_step")[1]._fn, [0]

    def step(arg, res, iw, w, mem):
        rc = real(arg, res, iw, w, mem)
        calls[0] += 1
        if calls[0] >= first_bad_call:
            res[0][3] = math.nan
        return rc

    return PLANT_FN(step)


@pytest.fixture
def patched_prepare(monkeypatch):
    """Replace what sim.prepare returns by ``edit(prepared)`` for the runs of one test."""
    original, keep = sim.prepare, []

    def install(edit):
        def prepare(*args, **kwargs):
            pr = original(*args, **kwargs)
            keep.append(edit(pr))  # keeps a ctypes callback alive during the run
            return pr

        monkeypatch.setattr(sim, "prepare", prepare)

    return install


def _assert_clean(run: sim.Run) -> None:
    for name in ("t", "x", "u", "S", "estimate", "ref"):
        assert np.isfinite(getattr(run, name)).all(), name
    n = len(run.u)
    assert len(run.t) == len(run.x) == len(run.estimate) == n + 1 == len(run.S) + 1


@pytest.mark.parametrize("controller", ["ESMC", "SMC"])
@pytest.mark.parametrize("substep", [1, 4])  # the first or the last substep goes bad
def test_nan_from_the_plant_is_a_fall_at_that_step(patched_prepare, controller, substep):
    sc = _scenario()
    intact = sim.simulate(sc, controller)
    assert intact.fell_at is None
    substeps = sc.simulation.substeps
    cb = _breaking_plant(BREAK_STEP * substeps + substep)

    def edit(pr):
        pr.plant.ctx.rk4 = ctypes.cast(cb, ctypes.c_void_p).value
        return cb

    patched_prepare(edit)
    run = sim.simulate(sc, controller)
    assert run.fell_at == pytest.approx((BREAK_STEP + 1) * sc.simulation.Ts, abs=1e-12)
    _assert_clean(run)
    assert len(run.u) == BREAK_STEP
    # up to the fall it is the unbroken run, bit for bit
    for name in ("x", "u", "S", "estimate"):
        got = getattr(run, name)
        np.testing.assert_array_equal(got, getattr(intact, name)[:len(got)])


def test_nan_from_the_plant_in_a_batch_summary(patched_prepare):
    sc = _scenario()
    cb = _breaking_plant(BREAK_STEP * sc.simulation.substeps + 1)
    pr = sim.prepare(sc, "ESMC")
    pr.plant.ctx.rk4 = ctypes.cast(cb, ctypes.c_void_p).value
    (s,) = sim.simulate_batch([pr], 1)
    assert s["fell"] == 1.0 and s["steps_done"] == BREAK_STEP
    assert all(math.isfinite(v) for v in s.values())


def test_non_finite_covariance_alone_is_a_fall(patched_prepare):
    """A NaN in Q reaches only the predicted covariance (SMC's voltages and the predicted
    state do not depend on it): the run falls at its first step."""
    sc = _scenario()

    def edit(pr):
        pr.arrays["Q"][7, 7] = math.nan  # the buffer the C code reads
        return None

    patched_prepare(edit)
    run = sim.simulate(sc, "SMC")
    assert run.fell_at == pytest.approx(sc.simulation.Ts, abs=1e-15)
    assert run.x.shape == (1, 6) and run.u.shape == (0, 2)
    _assert_clean(run)


@pytest.mark.parametrize("gain", [1e300, math.inf])
def test_absurd_gain_is_a_clean_fall(patched_prepare, gain):
    """K_theta so large that the voltage overflows: a fall at the first step, no NaN."""
    sc = _scenario()

    def edit(pr):
        pr.arrays["gains"][0] = gain
        return None

    patched_prepare(edit)
    run = sim.simulate(sc, "SMC")
    assert run.fell_at == pytest.approx(sc.simulation.Ts, abs=1e-15)
    _assert_clean(run)
