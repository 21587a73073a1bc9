"""Calibration: on numbers the project itself produced under known settings, the fit
recovers the settings the rows determine and flags those they cannot; deterministic;
flat directions; one-line refusals of bad usage."""

import json
import re

import numpy as np
import pytest

from sbr_codegen.cli import main
from sbr_codegen.runtime.scenario import ScenarioError, load_case
from sbr_codegen.studies.calibration import calibrate as C
from sbr_codegen.studies.calibration import open_settings as O
from sbr_codegen.studies.calibration.evaluate import Evaluator
from sbr_codegen.studies.claims import paper_of
from sbr_codegen.studies.claims.catalog import Claim, Measure, claims_of

DURATION = 2.0  # s: short runs keep each evaluation at a few milliseconds


@pytest.fixture(scope="module")
def short():
    return {n: load_case(n).with_changes(duration=DURATION) for n in C.CASES}


def _synthetic(short, rows, truth, digits=None):
    """What the project reports for ``rows`` under ``truth`` (other settings: defaults),
    optionally rounded to ``digits`` significant digits as the paper prints them."""
    claims = claims_of(short)
    values = dict(O.setting_values(short[1]), **truth)
    ev = Evaluator(short, claims)
    (m,) = ev.measure([values], rows)
    ev.close()
    return {k: float(f"{m[k].value:.{digits}g}") if digits else m[k].value for k in rows}


def test_recovers_the_identifiable_settings_and_flags_the_others(short):
    """Yaw amplitude from the delta rows, sampling time from Case 6's oscillation and
    voltage rows: recovered within 2 % / 3 %; the settling band, which no fitted row
    depends on, is reported undetermined over its whole box."""
    rows = ["3.max_delta_difference", "5.max_delta_difference", "6.smc_oscillation_end",
            "6.v_theta_difference_at_0_01s"]
    truth = {"delta_amplitude": 0.04, "Ts": 0.0018}
    targets = _synthetic(short, rows, truth)
    f = C.fit(rows, ["delta_amplitude", "Ts", "settle_band"], scenarios=short,
              targets=targets, seed=0)
    assert f.values["delta_amplitude"] == pytest.approx(0.04, rel=0.02)
    assert f.values["Ts"] == pytest.approx(0.0018, rel=0.03)
    assert f.cost < 1e-3
    assert "settle_band" in f.undetermined and "settle_band" not in f.active
    assert f.ranges["settle_band"] == (O.SETTINGS["settle_band"].lo, O.SETTINGS["settle_band"].hi)
    assert not {"delta_amplitude", "Ts"} & set(f.undetermined)


def test_one_row_two_settings_is_a_flat_direction(short):
    """One delta row cannot fix both amplitude and frequency: a flat direction mixing
    the two, and both reported as ranges wider than the fitted point."""
    rows = ["3.max_delta_difference"]
    targets = _synthetic(short, rows, {"delta_amplitude": 0.05, "delta_frequency": 0.12}, 2)
    f = C.fit(rows, ["delta_amplitude", "delta_frequency"], scenarios=short,
              targets=targets, seed=0)
    assert len(f.flat) == 1
    d = f.flat[0].direction
    assert abs(d["delta_amplitude"]) > 0.1 and abs(d["delta_frequency"]) > 0.1  # a mix
    assert set(f.undetermined) == {"delta_amplitude", "delta_frequency"}
    for n in f.undetermined:
        lo, hi = f.ranges[n]
        assert lo <= f.values[n] <= hi and hi > 1.2 * lo
    assert max(f.ranges[n][1] / f.ranges[n][0] for n in f.undetermined) > 1.5


def test_a_verdict_row_is_refused_and_a_spent_budget_still_gives_a_fit(short):
    """Paths the default fit never takes: a row that is a verdict (not a number) is refused
    before any run; a budget too small for the search stops it with a message, and the
    analysis still completes at the best point reached (here the start)."""
    with pytest.raises(ValueError, match=r"^1\.smc_stable is a verdict or a bound"):
        C.fit(["1.smc_stable"], ["Ts"], scenarios=short)
    rows = ["3.max_delta_difference"]
    said: list[str] = []
    counted: list[int] = []
    f = C.fit(rows, ["delta_amplitude"], scenarios=short, targets={rows[0]: 0.012}, seed=0,
              budget=2, samples_per_dim=4, progress=said.append, evaluated=counted.append)
    assert "evaluation budget spent" in said
    assert f.values == f.start and np.isfinite(f.cost) and f.rows == tuple(rows)
    # The progress bar's count: every evaluation told once, in batches as they finish.
    assert sum(counted) == f.n_evals and len(counted) > 1 and min(counted) >= 1


def test_region_samples_are_the_ends_of_the_undetermined_ranges():
    """classify.region_samples (only reached when a fit leaves an active setting
    undetermined): for each such setting, the region's points with its smallest and
    largest value, each once, at most ``limit``; settings outside the fit are skipped."""
    from types import SimpleNamespace

    from sbr_codegen.studies.calibration.classify import region_samples

    region = ({"a": 1.0, "b": 5.0}, {"a": 3.0, "b": 4.0}, {"a": 2.0, "b": 9.0})
    f = SimpleNamespace(undetermined=("a", "b", "c"), active=("a", "b"), region=region)
    picks = region_samples(f)
    assert picks == [region[0], region[1], region[2]]  # min a, max a (= min b), max b
    assert region_samples(f, limit=2) == [region[0], region[1]]
    assert region_samples(SimpleNamespace(undetermined=("c",), active=(), region=region)) == []


def test_the_linearised_pole_is_smc_only_and_tells_the_falling_case(short):
    """Case 1's SMC (K_theta = 2) falls at ~6.9 s, case 4's (K_theta = 50) does not
    (tests/test_closed_loops.py): a pole outside the unit circle for the first (measured
    growth 1.24 /s), none for the second (|lambda| = 1: the travel and yaw integrators).
    ESMC is refused (its loop includes the EKF)."""
    from sbr_codegen.studies.calibration.classify import linear_growth

    with pytest.raises(ValueError, match="covers SMC"):
        linear_growth(short[1], "ESMC", 1e-3)
    falling, standing = linear_growth(short[1], "SMC", 1e-3), linear_growth(short[4], "SMC", 1e-3)
    assert falling["growth_per_s"] > 0.5
    assert falling["growth_per_s"] == pytest.approx(np.log(falling["abs_lambda"]) / 1e-3)
    assert standing["abs_lambda"] <= 1 + 1e-9


def test_fit_is_deterministic_for_a_seed(short):
    rows = ["3.max_delta_difference", "6.smc_oscillation_end"]
    targets = {"3.max_delta_difference": 0.012, "6.smc_oscillation_end": 0.04}
    a, b = (C.fit(rows, ["delta_amplitude", "Ts"], scenarios=short, targets=targets, seed=3,
                  samples_per_dim=6)
            for _ in range(2))
    assert a.values == b.values and a.n_runs == b.n_runs
    assert a.residuals == b.residuals


def test_settings_map_onto_scenarios_and_back(short):
    values = dict(O.setting_values(short[1]), Ts=0.002, delta_amplitude=0.05, R_states=1e-6,
                  Q_L_r=1e-3, x_wm_dot0=0.2)
    sc = O.with_settings(short[4], values)
    assert O.setting_values(sc) == values
    assert all((sc.gains[c] == short[4].gains[c]).all() for c in sc.gains)
    assert (sc.rider.M_R, sc.rider.L_r) == (200.0, 3.0)
    for s in O.OPEN_SETTINGS:
        for v in (s.lo, s.hi, 0.5 * (s.lo + s.hi)):
            assert s.from_z(s.to_z(v)) == pytest.approx(v, rel=1e-12, abs=1e-300)


def test_runs_are_shared_between_cases_and_points(short):
    """Cases 1 and 4 run the same ESMC (K_theta = 2, 200 kg); the settling band is a
    metric, not a run input: two points differing only in it need no second run."""
    claims = claims_of(short)
    ev = Evaluator(short, claims)
    base = O.setting_values(short[1])
    rows = ["1.ekf_convergence_time", "4.table7_settling_time"]
    a, b = ev.measure([base, dict(base, settle_band=1e-4)], rows)
    assert ev.n_runs == 1
    assert a["1.ekf_convergence_time"] == b["1.ekf_convergence_time"]
    assert a["4.table7_settling_time"] != b["4.table7_settling_time"]
    ev.close()


def test_residuals_and_agreement():
    c = Claim("9.x", 2.0, (), lambda R, s: Measure(None))
    f = Claim("9.f", 0.96, (), lambda R, s: Measure(None), kind="remaining")
    assert f.residual(Measure(0.92)) == pytest.approx(1.0)  # 8 % left, not 4 %: ~ln 2
    assert f.residual(Measure(1.0)) == pytest.approx(-1.0)  # smooth through the truth
    assert f.agrees(0.97) and f.agrees(0.93) and not f.agrees(1.02) and not f.agrees(0.5)
    b = Claim("9.b", 200.0, (), lambda R, s: Measure(None), kind="bound")
    assert b.agrees(None) and b.agrees(210.0) and not b.agrees(190.0) and not b.fittable
    assert c.residual(Measure(4.0)) == pytest.approx(np.log(2.0))
    assert c.agrees(3.9) and not c.agrees(4.1) and not c.agrees(None)
    z = Claim("9.z", 0.0, (), lambda R, s: Measure(None), kind="zero", scale=1e-5)
    assert z.residual(Measure(2e-5)) == pytest.approx(2.0)
    assert z.agrees(-1e-5) and not z.agrees(1.1e-5)
    # a value that never settles still gives a finite, larger residual through its fit number
    assert c.residual(Measure(None, fit=8.0)) == pytest.approx(np.log(4.0))


def test_every_paper_key_has_a_measurement_and_the_default_rows_exist():
    claims = claims_of({n: load_case(n) for n in C.CASES})
    assert set(C.DEFAULT_FIT) <= set(claims)
    assert {"2.smc_stable", "3.max_delta_difference", "6.esmc_oscillation_end",
            "1.ekf_convergence_time", "4.table7_settling_time",
            "1.fig29_esmc_stable_up_to_M_R"} <= set(claims)
    assert {c.kind for c in claims.values()} == {"ratio", "remaining", "zero", "bound", "bool"}


@pytest.mark.parametrize("argv, message", [
    (["calibrate", "--fit", "3.max_delta_difference,9.nonsense"], "unknown 9.nonsense"),
    (["calibrate", "--fit", "2.smc_stable"], "unknown 2.smc_stable"),
    (["calibrate", "--settings", "Ts,bogus"], "unknown bogus"),
])
def test_bad_usage_is_one_line_and_exit_2(argv, message, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_cli_writes_strict_json_and_a_loadable_overlay(tmp_path, capsys):
    """A small calibration end to end through the command line."""
    out = tmp_path / "cal"
    assert main(["calibrate", "--fit", "3.max_delta_difference,5.max_delta_difference",
                 "--settings", "delta_amplitude", "--duration", str(DURATION),
                 "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    d = json.loads((out / "calibration.json").read_text())
    assert d == printed
    assert isinstance(d["settings"]["delta_amplitude"], float)
    assert d["claims"]["3.max_delta_difference"]["class"] in ("reproduced", "explained")
    assert {c["class"] for c in d["claims"].values()} <= {"reproduced", "explained",
                                                          "contradiction"}
    assert "NaN" not in (out / "calibration.json").read_text()
    sc = load_case(3, out / "calibrated.toml")  # the overlay loads under defaults.toml's rules
    assert sc.reference.delta_amplitude == pytest.approx(d["settings"]["delta_amplitude"])
    assert (out / "calibration.md").read_text().startswith("# Calibration")


def test_overlay_is_validated_like_defaults(tmp_path):
    good = tmp_path / "cal.toml"
    good.write_text("[simulation]\nTs = 0.002\n[reference]\ndelta_amplitude = 0.04\n"
                    "[ekf]\nR_diag = [1e-8, 1e-8, 1e-8, 1e-8, 1e-8, 1e-8]\n")
    sc = load_case(6, good)
    assert sc.simulation.Ts == 0.002 and sc.reference.delta_amplitude == 0.04
    assert sc.ekf.R[0, 0] == 1e-8 and sc.simulation.duration == 60.0  # the rest: defaults
    assert paper_of(sc).v_theta_difference_at_0_01s == 2.5  # the case file still applies
    for text, message in [("[simulation]\nTs = -1.0\n", "simulation.Ts = -1.0"),
                          ("[simulation]\nTz = 1.0\n", "unknown key simulation.Tz"),
                          ("[rider]\nM_R = 1.0\n", "[rider] is not a section of defaults"),
                          ("[ekf]\nR_diag = [1.0]\n", "ekf.R_diag"),
                          ("Ts = = 1\n", "not valid TOML")]:
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ScenarioError, match=message.replace("[", r"\[")):
            load_case(1, bad)


@pytest.mark.parametrize("command", [["simulate", "--case", "1"], ["reproduce"],
                                     ["sweep", "--mr", "0:1:2", "--lr", "0:1:2"]])
def test_defaults_with_a_bad_file_is_a_one_line_refusal(command, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\nsubsteps = 0\n")
    out = tmp_path / "out"
    assert main([*command, "--defaults", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "simulation.substeps = 0" in err
    assert not out.exists()
    assert main([*command, "--defaults", str(tmp_path / "missing.toml"),
                 "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err and not out.exists()


def test_simulate_and_reproduce_run_over_an_overlay(tmp_path, capsys):
    overlay = tmp_path / "cal.toml"
    overlay.write_text("[simulation]\nTs = 0.002\n[reference]\ndelta_amplitude = 0.05\n")
    out = tmp_path / "sim"
    assert main(["simulate", "--case", "6", "--duration", "0.5", "--defaults", str(overlay),
                 "--out", str(out)]) == 0
    d = json.loads((out / "summary.json").read_text())
    assert d["settings"]["simulation"]["Ts"] == 0.002 and d["ESMC"]["steps"] == 250
    out = tmp_path / "rep"
    assert main(["reproduce", "--cases", "6", "--duration", "0.5", "--defaults", str(overlay),
                 "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "SMC (calibrated)" in report and "column *calibrated*" in report
    summary = json.loads((out / "summary.json").read_text())
    assert summary["calibrated"]["settings"]["simulation"]["Ts"] == 0.002
    assert summary["settings"]["simulation"]["Ts"] == 0.001


def test_a_fit_reports_the_measures_of_its_fitted_point(short):
    """The measures a fit reports are those of the point it returns (the same rows
    measured again there), not of another point it evaluated on the way."""
    rows = ["3.max_delta_difference"]
    targets = _synthetic(short, rows, {"delta_amplitude": 0.04})
    f = C.fit(rows, ["delta_amplitude"], scenarios=short, targets=targets, seed=0)
    assert f.values != f.start
    again = _synthetic(short, rows, f.values)
    assert {k: m.value for k, m in f.measures.items()} == again


def test_a_block_linking_two_groups_is_fitted_jointly_and_the_ekf_scaling_is_exact(short):
    """Rows read from the EKF's estimates depend on both the sampling time and the EKF's
    covariances: the screen links the two groups into one block (each group searched,
    then the block fitted jointly, a short polish of at most four least-squares steps);
    and with every P0, Q and R setting offered the fit checks the EKF's exact invariance
    (all scaled by one factor leave the estimates unchanged, flat.ekf_scaling) and reports
    it as the one exact flat direction, over those seven settings only, which leaves each
    of them undetermined. Fitted to the paper's numbers (0.96 and 0.93 of the truth at
    0.5 s), which the defaults miss."""
    from sbr_codegen.studies.calibration.evaluate import z_of
    from sbr_codegen.studies.calibration.flat import EKF_SCALING

    rows = ["1.ekf_M_R_fraction_at_0_5s", "1.ekf_L_r_fraction_at_0_5s"]
    names = [*EKF_SCALING, "Ts"]
    said: list[str] = []
    f = C.fit(rows, names, scenarios=short, seed=0, samples_per_dim=2, progress=said.append)
    assert f.blocks == ((tuple(rows), ("sampling", "ekf")),)
    evals = [int(re.search(r"(\d+) evaluations", s)[1]) for s in said]
    assert said[3].startswith("block of 2 rows, groups sampling, ekf")
    # least_squares' max_nfev = 4: four residual evaluations, each with its Jacobian's 8
    assert 0 < evals[3] - evals[2] <= 4 * (1 + len(names))
    (exact,) = [fl for fl in f.flat if fl.exact]
    assert set(exact.direction) == set(EKF_SCALING)
    assert all(c > 0 for c in exact.direction.values())  # scaled together, one sign
    assert exact.singular_value <= 1.0  # the rows moved by less than their rounding
    # a factor of 10 (the box allows it), towards the side of the box with more room
    # (where the fit ends in the box moves with the last digits of the rows)
    z = np.array(z_of(f.values, EKF_SCALING))
    v = np.array(list(exact.direction.values()))
    side = "+" if np.min((1 - z) / v) >= np.min(z / v) else "-"
    assert f"scaled together by 10^{side}1 moved" in exact.note
    assert set(EKF_SCALING) <= set(f.undetermined)


def test_a_whole_run_search_samples_at_least_two_points_per_setting(short, monkeypatch):
    """Where a row needs whole runs to rank points (a delta row: no ranking horizon), the
    group search draws an eighth of ``samples_per_dim`` per setting, but never fewer than
    two (times three for a single setting), plus two: here 2 + 2 * 3 points for 4 // 8 = 0."""
    drawn: list[tuple[int, int]] = []
    latin = C._latin_hypercube

    def spy(rng, n, dim):
        drawn.append((n, dim))
        return latin(rng, n, dim)

    monkeypatch.setattr(C, "_latin_hypercube", spy)
    rows = ["3.max_delta_difference"]
    assert C.claims_of(short)[rows[0]].ranking is None  # a whole-run row
    C.fit(rows, ["delta_amplitude"], scenarios=short, targets={rows[0]: 0.012}, seed=0,
          budget=2, samples_per_dim=4)
    assert drawn == [(2 + 2 * 3, 1)]
