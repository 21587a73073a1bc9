"""Closed-loop behaviour on the generated functions (paper cases, shortened where possible)."""

import json

import numpy as np
import pytest

from sbr_codegen.cli import main
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.reproduce import cases
from tests import golden


def test_unstable_configuration_falls_cleanly():
    """Case 1's SMC (K_theta = 2, nominal rider against 200 kg / 3 m) falls; no NaN leaks."""
    run = sim.simulate(load_case(1).with_changes(duration=10.0), "SMC")
    assert run.fell_at is not None and 5.0 < run.fell_at < 10.0
    assert np.isfinite(run.x).all() and np.isfinite(run.u).all()
    assert np.abs(run.x[:, 0]).max() < np.pi / 2
    assert len(run.t) == len(run.x) == len(run.u) + 1
    assert run.t[-1] == pytest.approx(run.fell_at - 0.001)


def test_open_loop_unstable_plant_falls_with_zero_gains_on_the_pitch():
    sc = load_case(3).with_changes(duration=20.0)
    pr_gains = np.array([1e-9, 1e-9, 1.0, 1.0])
    run = sim.simulate(sc.with_gains("SMC", pr_gains), "SMC")
    assert run.fell_at is not None and np.isfinite(run.x).all()


def test_ekf_mass_converges_at_upper_limit_and_esmc_stays_bounded():
    run = sim.simulate(load_case(1).with_changes(duration=10.0), "ESMC")
    assert run.fell_at is None
    assert run.estimate[-1, 0] == pytest.approx(200.0, rel=0.02)
    assert np.abs(run.x[:, 0]).max() < 1e-3  # pitch error stays bounded, far from falling
    # and the L_r estimate is measured, not assumed (reported by `reproduce`)
    assert np.isfinite(run.estimate[:, 1]).all()


def test_smc_never_sees_the_true_rider():
    """SMC's voltages do not depend on the true rider except through the states."""
    sc = load_case(4).with_changes(duration=0.002)
    r1 = sim.simulate(sc, "SMC")
    heavier = sc.with_changes(M_R=250.0)
    r2 = sim.simulate(heavier, "SMC")
    assert r1.u[0, 0] == r2.u[0, 0]  # same first measurement, same control
    assert r1.x[1, 1] != r2.x[1, 1]  # different plants


def test_simulate_cli_writes_series_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "c4"
    assert main(["simulate", "--case", "4", "--duration", "2", "--out", str(out), "--csv"]) == 0
    for name in ("timeseries.npz", "timeseries.csv", "summary.json", "states.png", "ekf.png"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["ESMC"]["v_theta_initial"] == pytest.approx(0.8, abs=1e-3)
    assert s["SMC"]["v_theta_initial"] == pytest.approx(9.8, abs=1e-3)
    data = np.load(out / "timeseries.npz")
    assert data["ESMC_x"].shape == (2001, 6) and np.isfinite(data["ESMC_x"]).all()
    assert not list(out.glob(".*"))  # no temp files left behind


def test_reproduce_end_to_end_on_a_short_duration(tmp_path, update_goldens, capsys):
    out = tmp_path / "res"
    assert main(["reproduce", "--out", str(out), "--duration", "1.0", "--jobs", "2"]) == 0
    progress = [line.split("]")[0] for line in capsys.readouterr().err.splitlines()
                if line.startswith("[")]
    assert progress == [f"[{i}/7" for i in range(1, 8)]  # in case order, from 2 processes
    s = json.loads((out / "summary.json").read_text())
    assert set(s["cases"]) == {str(n) for n in range(1, 8)}
    for case in s["cases"].values():
        assert {"ESMC", "SMC", "ekf", "comparison", "verdicts"} <= case.keys()
        assert case["ESMC"]["fell"] is False and case["ESMC"]["fell_at"] is None
    # the R alternative: its variance under the scenario key's name, every case run again
    assert s["ekf_R_alternative"]["R_diag"] == cases.R_ALTERNATIVE
    assert set(s["ekf_R_alternative"]["cases"]) == set(s["cases"])
    report = (out / "report.md").read_text()
    golden.check("reproduce_1s/report.md", report, update_goldens)
    for png in ("case1_states.png", "case7_states.png", "ekf_case1.png", "ekf_case5.png",
                "fig28.png"):
        assert (out / png).stat().st_size > 10_000, png
    assert (out / "case1.gif").stat().st_size > 10_000


def test_series_block_gives_separate_contiguous_arrays():
    """One block, views that neither overlap nor alias: each is C-contiguous (the rollout
    writes it row by row) and writing one leaves the others as they were."""
    arrays = sim.series_block([(5, 6), (4, 2), (5, 2), (4, 2)])
    assert [a.shape for a in arrays] == [(5, 6), (4, 2), (5, 2), (4, 2)]
    for i, a in enumerate(arrays):
        assert a.flags.c_contiguous and a.dtype == np.float64
        a[...] = i
    for i, a in enumerate(arrays):
        assert (a == i).all()


@pytest.mark.skipif(__import__("platform").libc_ver()[0] != "glibc", reason="glibc's allocator")
def test_a_repeated_simulate_reuses_memory_instead_of_faulting_it_in():
    """The series in one block (series_block): from the second run on, a run's memory is
    the previous run's, not fresh pages (a page fault per 4 KiB). The bench's run, 20 s of
    the full state: its series are 1.9 MB, 468 pages, which with one array per series
    (below glibc's threshold to keep freed memory) faulted in anew at every run."""
    import resource

    sc = load_case(1).with_changes(duration=20.0)
    faults = []
    for _ in range(3):
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        run = sim.simulate(sc, "ESMC")
        faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
        del run
    series_pages = (sc.n_steps + 1) * (6 + 2 + 2 + 2) * 8 // 4096
    assert faults[-1] < 0.05 * series_pages, faults
