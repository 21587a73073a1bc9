"""The summaries a sweep keeps of each run (computed online in C, ``rollout.c``) equal the
same quantities computed by :mod:`sbr_codegen.runtime.metrics` from the full run.

The grid mixes every kind of run: settled after a while (ESMC), inside the band from
the start, never settled, and fallen (SMC at 250 kg / 3 m with K_theta = 2).
"""

import math

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import metrics, signals, sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.claims import PAIR
from sbr_codegen.studies.reproduce import sweep

MR, LR = np.array([0.0, 120.0, 250.0]), np.array([0.5, 3.0])
K_THETA = {"ESMC": 3.0, "SMC": 2.0}  # ESMC's differs from case 1's gains


@pytest.fixture(scope="module")
def base():
    return load_case(1).with_changes(duration=8.0, settle_band=2e-4, skip=0.5)


@pytest.fixture(scope="module")
def full_runs(base):
    """(controller, i, j) -> (scenario of that grid point, its full run)."""
    out = {}
    for ctrl in PAIR:
        gains = base.gains[ctrl].copy()
        gains[0] = K_THETA[ctrl]
        for i, m in enumerate(MR):
            for j, lr in enumerate(LR):
                sc = base.with_changes(M_R=float(m), L_r=float(lr)).with_gains(ctrl, gains)
                out[ctrl, i, j] = sc, sim.simulate(sc, ctrl)
    return out


def _metrics(sc, run, n=None):
    n = len(run.t) if n is None else n
    delta_d = signals.reference_signal(sc, len(run.t))[:n, 3]
    return metrics.run_metrics(run.t[:n], run.x[:n], run.u[:, 0], delta_d, run.fell_at,
                               settle_band=sc.simulation.settle_band, skip=sc.simulation.skip,
                               theta_d=signals.reference_signal(sc, len(run.t))[:n, 0])


def test_the_grid_has_every_kind_of_run(full_runs):
    kinds = set()
    for sc, run in full_runs.values():
        m = _metrics(sc, run)
        kinds.add("fell" if m["fell"] else "never settled" if m["settling_time"] is None
                  else "settled at 0" if m["settling_time"] == 0 else "settled later")
    assert kinds == {"fell", "never settled", "settled at 0", "settled later"}


def _none_as_nan(v):
    return math.nan if v is None else v


def test_sweep_equals_metrics_of_the_full_runs(base, full_runs):
    res = sweep.sweep(base, MR, LR, K_THETA, threads=2)
    for (ctrl, i, j), (sc, run) in full_runs.items():
        m = _metrics(sc, run)
        where = f"{ctrl} at M_R={MR[i]}, L_r={LR[j]}"
        assert res[f"{ctrl}_fell"][i, j] == m["fell"], where
        np.testing.assert_equal(res[f"{ctrl}_fell_at"][i, j], _none_as_nan(m["fell_at"]), where)
        np.testing.assert_equal(res[f"{ctrl}_settling_time"][i, j],
                                _none_as_nan(m["settling_time"]), where)
        assert res[f"{ctrl}_max_abs_v_theta"][i, j] == m["max_abs_v_theta"], where
        assert res[f"{ctrl}_M_R_hat"][i, j] == run.estimate[-1, 0], where
        assert res[f"{ctrl}_L_r_hat"][i, j] == run.estimate[-1, 1], where


def test_batch_summary_equals_metrics_of_the_full_runs(base, full_runs):
    """Every field of the C summary. max |theta_p| after skip is over the states the
    controller acted on: all but the final one of an upright run, all of a fallen one."""
    keys = list(full_runs)
    preps = [sim.prepare(sc, ctrl) for (ctrl, _, _), (sc, _) in
             ((k, full_runs[k]) for k in keys)]
    for k, s in zip(keys, sim.simulate_batch(preps, 2), strict=True):
        sc, run = full_runs[k]
        fell = run.fell_at is not None
        acted = _metrics(sc, run, len(run.u) + fell)
        assert s["steps_done"] == len(run.u) and s["fell"] == float(fell), k
        assert s["max_abs_theta_after_skip"] == acted["max_abs_theta_after_skip"], k
        assert s["max_abs_v_theta"] == _metrics(sc, run)["max_abs_v_theta"], k
        assert s["x_wm_end"] == run.x[-1, 2], k
        assert (s["M_R_hat"], s["L_r_hat"]) == tuple(run.estimate[-1]), k
        last, n = s["last_outside_band"], len(run.u)
        settled = None if fell or last >= n else (last + 1) * sc.simulation.Ts
        assert settled == _metrics(sc, run)["settling_time"], k


def test_a_batch_run_from_another_state_with_other_gains_is_that_run(base):
    """prepare's overrides (initial state, gains, plant) are what the batch runs."""
    x0 = np.array([2e-3, -1e-2, 0.1, 0.0, 0.05, 0.0])
    gains = np.array([4.0, 1.5, 2.0, 0.5])
    p_plant = base.plant_params(M_R=150.0, L_r=2.0)
    (s,) = sim.simulate_batch([sim.prepare(base, "ESMC", p_plant=p_plant, gains=gains,
                                           x0=x0)], 1)
    initial = dict(zip(g.STATE_NAMES, x0, strict=True))
    sc = base.with_changes(M_R=150.0, L_r=2.0, **initial).with_gains("ESMC", gains)
    run = sim.simulate(sc, "ESMC")
    assert s["x_wm_end"] == run.x[-1, 2] and s["M_R_hat"] == run.estimate[-1, 0]
    assert s["max_abs_v_theta"] == np.abs(run.u[:, 0]).max()


def test_unknown_controller_is_refused():
    with pytest.raises(ValueError, match="^unknown controller 'PID'; known: ESMC, SMC, LQR, ELQR$"):
        sim.simulate(load_case(1), "PID")
