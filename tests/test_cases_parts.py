"""The parts of a case's result (``studies/cases.py``) on constructed runs, where the
answer is known: why an EKF number is None, what a run's metrics add (the last state,
the length), and what a summary-only run can and cannot say."""

import dataclasses

import numpy as np
import pytest

from sbr_codegen.runtime import metrics, sim
from sbr_codegen.runtime.comparison import COMPARISON_ROWS
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.reproduce import cases
from sbr_codegen.timing import PartTimes


def _run(t: np.ndarray, est: np.ndarray) -> sim.Run:
    n = len(t)
    x = np.zeros((n, 6))
    x[:, 2] = np.arange(n)  # x_wm: the sample number, so the last state is known
    return sim.Run("ESMC", t, x, np.ones((n - 1, 2)), np.zeros((n - 1, 2)), est,
                   np.zeros((n - 1, 6)), None)


@pytest.mark.parametrize("M_R,L_r,t_end,est_end,m_reason,l_reason", [
    (0.0, 3.0, 1.0, (0.0, 3.0), "the truth is 0", None),
    (200.0, 3.0, 0.4, (200.0, 3.0), "the run ended before 0.5 s",
     "the run ended before 0.5 s"),
    # at 0.5 s L_r_hat is half way to 1.7e308: 0.85e308 / 0.1 overflows a double
    (200.0, 0.1, 1.0, (200.0, 1.7e308), None, metrics.OVERFLOW),
])
def test_why_the_fraction_at_half_a_second_is_none(M_R, L_r, t_end, est_end, m_reason,
                                                   l_reason):
    sc = load_case(1).with_changes(M_R=M_R, L_r=L_r)
    t = np.linspace(0.0, t_end, 11)
    est = np.linspace((80.0, 1.8), est_end, 11)
    out = cases.ekf_convergence(_run(t, est), sc)
    for name, reason in (("M_R", m_reason), ("L_r", l_reason)):
        m = out[name]
        if reason is None:
            assert m["fraction_at_0.5s"] is not None
            assert "fraction_at_0.5s" not in m["null_reasons"]
        else:
            assert m["fraction_at_0.5s"] is None
            assert m["null_reasons"]["fraction_at_0.5s"] == reason
    assert out["M_R"]["initial"] == 80.0 and out["L_r"]["initial"] == 1.8


@pytest.mark.parametrize("n", [1, 4])
def test_controller_metrics_add_the_last_state_and_the_length(n):
    """x_wm_end is the state after the last control (the last sample), never None; a run
    that fell during its first period (one sample) has no other metric."""
    sc = load_case(1)
    run = _run(np.arange(n) * 1e-3, np.full((n, 2), (80.0, 1.8)))
    m = cases.controller_metrics(run, sc)
    assert m["x_wm_end"] == n - 1 and m["steps"] == n - 1
    assert "x_wm_end" not in m["null_reasons"]
    assert (m["max_abs_v_theta"] is None) == (n == 1)


def test_a_summary_only_run_gives_its_final_estimates_and_says_what_it_lacks():
    """Case 4 (true rider 200 kg / 3 m) over 50 ms: the summary's final errors are those
    of the full run; every other EKF and comparison number is None for lack of series."""
    sc = load_case(4).with_changes(duration=0.05)
    summary = cases.run_summary(sc)
    full = cases.run_scenario(sc)[1]
    for c in ("ESMC", "SMC"):
        assert summary.metrics[c]["steps"] == 50
        assert summary.metrics[c]["x_wm_end"] == full.metrics[c]["x_wm_end"]
    for name, truth, initial in (("M_R", 200.0, 80.0), ("L_r", 3.0, 1.8)):
        e, f = summary.ekf[name], full.ekf[name]
        assert (e["truth"], e["initial"]) == (truth, initial) == (f["truth"], f["initial"])
        assert e["final_error"] == f["final_error"]
        assert e["final_error_pct"] == f["final_error_pct"]
        for key in ("fraction_at_0.5s", "time_within_1pct", "time_within_4pct",
                    "overshoot_pct"):
            assert e[key] is None and e["null_reasons"][key] == metrics.SUMMARY_ONLY, key
        assert "final_error" not in e["null_reasons"]
    comparison = summary.comparison
    keys = [k for k, _, _ in COMPARISON_ROWS] + ["v_theta_difference_at_0.01s"]
    assert all(comparison[k] is None for k in keys)
    assert comparison["null_reasons"] == dict.fromkeys(keys, metrics.SUMMARY_ONLY)


def test_one_controller_alone_has_no_comparison_and_no_table_verdicts():
    sc = load_case(4).with_changes(duration=0.05, controllers=["SMC"])
    runs, res = cases.run_scenario(sc)
    assert list(runs) == ["SMC"] and res.comparison is None and res.ekf is None
    assert "comparison" not in res.to_json() and "ekf" not in res.to_json()
    summary = cases.run_summary(sc)
    assert summary.comparison is None and summary.ekf is None
    assert set(res.verdicts) == set(cases.verdicts(res.paper, res)) == {"smc_stable"}


def test_the_r_alternative_is_the_esmc_run_with_r_1e_6():
    sc = load_case(4).with_changes(duration=0.2)
    alt = cases.r_alternative(sc)
    run = sim.simulate(sc.with_changes(R=np.eye(6) * 1e-6), "ESMC")
    assert cases.R_ALTERNATIVE == 1e-6
    assert alt["ESMC_fell"] is False and alt["ESMC_fell_at"] is None
    assert alt["M_R"]["final_error"] == run.estimate[-1, 0] - 200.0
    assert alt["L_r"]["final_error"] == run.estimate[-1, 1] - 3.0
    default = cases.run_scenario(sc)[1].ekf
    assert alt["M_R"]["final_error"] != default["M_R"]["final_error"]


def test_settings_report_what_was_changed():
    sc = load_case(4).with_changes(Ts=0.002, R=np.eye(6) * 1e-6, substeps=3)
    s = cases.settings_of(sc)
    assert s["simulation"]["Ts"] == 0.002 and s["simulation"]["substeps"] == 3
    assert s["R_diag"] == [1e-6] * 6
    assert s["initial_state"] == list(sc.x0) and len(s["P0_diag"]) == len(s["Q_diag"]) == 8


def test_a_run_ending_exactly_at_half_a_second_overflows_rather_than_ends_early():
    """The run's last sample is at 0.5 s (the one before it earlier): the fraction is None
    because 1.7e308 / 0.1 overflows a double, not because the run ended before 0.5 s."""
    sc = load_case(1).with_changes(M_R=200.0, L_r=0.1)
    t = np.linspace(0.0, 0.5, 11)
    est = np.linspace((80.0, 1.8), (200.0, 1.7e308), 11)
    m = cases.ekf_convergence(_run(t, est), sc)["L_r"]
    assert m["fraction_at_0.5s"] is None
    assert m["null_reasons"]["fraction_at_0.5s"] == metrics.OVERFLOW


def test_the_parts_of_a_case_are_timed_under_their_names():
    """case_study (run_scenario, then the R alternative) adds its seconds to the parts
    "simulate" and "metrics" only, each of them timed."""
    times = PartTimes()
    cases.case_study(load_case(4).with_changes(duration=0.05), times)
    assert set(times.seconds) == {"simulate", "metrics"}
    assert all(s > 0 for s in times.seconds.values())
    alone = PartTimes()
    cases.r_alternative(load_case(4).with_changes(duration=0.05), alone)
    assert set(alone.seconds) == {"simulate", "metrics"}


def test_the_case_study_judges_the_ekf_under_both_r_where_the_paper_quotes_it():
    """Case 1 carries Fig 16's claims: its EKF verdicts are those of its own ESMC run
    (default R) and of the R alternative, each with that run's numbers."""
    sc = load_case(1).with_changes(duration=0.6)
    _, res, alt = cases.case_study(sc)
    assert res.ekf_verdicts == cases.ekf_verdicts(res.paper, res.ekf, alt)
    for label, ekf in (("default", res.ekf), ("alternative", alt)):
        assert res.ekf_verdicts[label]["fraction_M_R"] == ekf["M_R"]["fraction_at_0.5s"]
        assert res.ekf_verdicts[label]["fraction_L_r"] == ekf["L_r"]["fraction_at_0.5s"]
    assert res.ekf_verdicts["default"]["fraction_M_R"] != \
        res.ekf_verdicts["alternative"]["fraction_M_R"]
    assert res.to_json()["ekf_verdicts"] == res.ekf_verdicts


def test_a_summary_only_run_that_falls_says_when():
    """Case 1's SMC falls within 10 s: the summary-only metrics give the full run's fall."""
    sc = load_case(1).with_changes(duration=10.0, controllers=["SMC"])
    fell_at = sim.simulate(sc, "SMC").fell_at
    m = cases.run_summary(sc).metrics["SMC"]
    assert fell_at is not None
    assert m["fell"] is True and m["fell_at"] == fell_at


def test_settings_of_a_mujoco_run_state_its_mujoco_settings():
    """On the MuJoCo plant the report states the [mujoco] section as set (vectors as
    lists, every other value as it is); on the generated plant there is no such section."""
    sc = load_case(1).with_changes(model="mujoco")
    s = cases.settings_of(sc)["mujoco"]
    assert s == {k: list(v) if isinstance(v, tuple) else v
                 for k, v in dataclasses.asdict(sc.mujoco).items()}
    assert s["integrator"] == sc.mujoco.integrator and isinstance(s["integrator"], str)
    assert s["friction"] == list(sc.mujoco.friction)
    assert "mujoco" not in cases.settings_of(load_case(1))
