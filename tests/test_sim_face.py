"""What a notebook user sees of a run (``runtime/sim.py``): the one-line repr, the
DataFrame's columns and held values, and ``summarize``, the run that keeps only its
summary, against the full run of the same scenario."""

import re
import sys

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case


def _run(fell_at=None) -> sim.Run:
    """Three samples 1 ms apart, every value distinct (so a swapped column shows)."""
    t = np.array([0.0, 1e-3, 2e-3])
    x = np.arange(18.0).reshape(3, 6)
    u, S = 100 + np.arange(4.0).reshape(2, 2), 200 + np.arange(4.0).reshape(2, 2)
    ref = 300 + np.arange(12.0).reshape(2, 6)
    est = np.array([[80.0, 1.8], [90.04, 2.0], [123.46, 2.3456]])
    return sim.Run("ESMC", t, x, u, S, est, ref, fell_at)


@pytest.mark.parametrize("fell_at,end", [(None, "upright"), (3e-3, "fell at 0.003 s")])
def test_repr_is_samples_span_end_and_final_estimate(fell_at, end):
    """One line: the samples, the span (ms), the end and the final estimate (0.1 kg, 0.01 m)."""
    assert repr(_run(fell_at)) == (f"Run(ESMC, 3 samples over 0.002 s, {end}, M_R_hat 123.5 kg,"
                                   " L_r_hat 2.35 m)")


def test_dataframe_columns_in_order_with_held_values():
    pd = pytest.importorskip("pandas")
    run = _run()
    df = run.to_dataframe()
    assert list(df.columns) == [*g.STATE_NAMES, "v_theta", "v_delta", "S_theta", "S_delta",
                                *g.REFERENCE_NAMES, "M_R_hat", "L_r_hat"]
    assert isinstance(df.index, pd.Index) and df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), run.t)
    np.testing.assert_array_equal(df[list(g.STATE_NAMES)].to_numpy(), run.x)
    np.testing.assert_array_equal(df[["M_R_hat", "L_r_hat"]].to_numpy(), run.estimate)
    held = df[["v_theta", "v_delta", "S_theta", "S_delta", *g.REFERENCE_NAMES]].to_numpy()
    np.testing.assert_array_equal(held[:-1], np.c_[run.u, run.S, run.ref])
    assert np.isnan(held[-1]).all()  # held over [t_k, t_k+1): nothing after the last sample


def test_dataframe_without_pandas_says_how_to_get_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if pandas were not installed
    want = "Run.to_dataframe needs pandas (pip install pandas)"
    with pytest.raises(ImportError, match=f"^{re.escape(want)}$"):
        _run().to_dataframe()


@pytest.mark.parametrize("controller", ["ESMC", "SMC"])
def test_summarize_is_the_full_runs_summary(controller):
    """Case 1 over 8 s: SMC falls at 6.917 s, ESMC stays up; the summary's counts, final
    state and estimates and largest voltage are the full run's."""
    sc = load_case(1).with_changes(duration=8.0)
    run, s = sim.simulate(sc, controller), sim.summarize(sc, controller)
    assert s["steps_done"] == len(run.u) and s["fell"] == float(run.fell_at is not None)
    assert (controller == "SMC") == (run.fell_at is not None)
    assert s["x_wm_end"] == run.x[-1, 2]
    assert (s["M_R_hat"], s["L_r_hat"]) == tuple(run.estimate[-1])
    assert s["max_abs_v_theta"] == np.abs(run.u[:, 0]).max()
    assert sim.fell_time(sc, s["steps_done"]) == run.fell_at
