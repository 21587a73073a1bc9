"""The verdicts (``studies/claims/rules.py``, as ``studies/reproduce/cases.py`` applies
them) on constructed numbers: inside, on and outside the factor-2 band, both signs, and the
EKF's convergence thresholds. No simulation runs here except where a function needs one;
the inputs are made up so the answers are known."""


import numpy as np
import pytest

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.comparison import COMPARISON_ROWS
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies import claims
from sbr_codegen.studies.claims import Paper
from sbr_codegen.studies.reproduce import cases, reproduction
from sbr_codegen.studies.reproduce.cases import CaseResult


@pytest.mark.parametrize("ours,paper,inside", [
    (1.0, 1.0, True),
    (1.5, 1.0, True), (0.7, 1.0, True),            # inside the band
    (2.0, 1.0, True), (0.5, 1.0, True),            # on its edges (inclusive)
    (2.0 * (1 + 1e-12), 1.0, False),               # just outside, above ...
    (0.5 * (1 - 1e-12), 1.0, False),               # ... and below
    (3.0, 1.0, False), (0.1, 1.0, False),
    (-1.5, -1.0, True), (-0.7, -1.0, True), (-3.0, -1.0, False),  # both negative
    (-1.5, 1.0, False), (1.5, -1.0, False), (-1.0, 1.0, False),  # a sign flip never agrees
    (4e-4, 2e-4, True), (4.0001e-4, 2e-4, False),  # scale free
    (0.0, 1.0, False), (None, 1.0, False), (1.0, 0.0, False),   # nothing to compare
])
def test_a_ratio_agrees_within_a_factor_two_with_the_same_sign(ours, paper, inside):
    assert claims.FACTOR == 2.0
    assert claims.agrees("ratio", ours, paper) is inside


def test_the_calibration_judges_by_the_same_rule():
    """A claim of the calibration's catalog agrees exactly when the report's rule says so,
    on both signs (one engine: a sign flip cannot read reproduced in one and not the other)."""
    from sbr_codegen.studies.claims.catalog import claims_of

    claim = claims_of({4: load_case(4)})["4.esmc_v_theta_initial"]
    for ours in (0.8, 1.5, -0.8, -1.5, 3.0, 0.3):
        assert claim.agrees(ours) is claims.agrees("ratio", ours, 0.8) is (0.4 <= ours <= 1.6)


@pytest.mark.parametrize("kind,ours,paper,inside", [
    # "remaining": the error left, 1 - value, within a factor two and on the same side
    ("remaining", 0.97, 0.96, True), ("remaining", 0.93, 0.96, True),
    ("remaining", 0.99, 0.96, False), ("remaining", 0.90, 0.96, False),
    ("remaining", 1.02, 0.96, False),                  # past the truth: the other side
    # "zero": reported as 0, agrees when |ours| is at most the scale
    ("zero", 1e-5, 0.0, True), ("zero", -1e-5, 0.0, True), ("zero", 1.1e-5, 0.0, False),
    # "bound": the paper's number is a lower bound; never happening agrees
    ("bound", None, 200.0, True), ("bound", 200.0, 200.0, True), ("bound", 190.0, 200.0, False),
    # "bool": a verdict, equal or not
    ("bool", True, True, True), ("bool", False, True, False), ("bool", None, False, False),
])
def test_each_kind_of_claim_agrees_by_its_own_rule(kind, ours, paper, inside):
    assert claims.agrees(kind, ours, paper, scale=claims.TABLE7_SCALE) is inside


def test_a_verdict_carries_its_note():
    """judge() keeps the qualification of a verdict (e.g. a run fell, so a difference covers
    the common span only) beside the rule's answer, into summary.json."""
    v = claims.judge("4.x", "ratio", 1.0, 1.5, note="over the common span only")
    assert v.reproduced and v.note == "over the common span only"
    assert v.to_json() == {"paper": 1.5, "ours": 1.0, "verdict": "reproduced",
                           "note": "over the common span only"}
    assert "note" not in claims.judge("4.x", "ratio", 9.0, 1.5).to_json()
    assert v.key == "4.x" and v.verdict == "reproduced"


def test_a_zeros_resolution_is_its_scale_one_unless_given():
    """A "zero" claim agrees when |ours| is at most its scale: 1 unless one is given, and
    judge() passes the claim's own (Table 7's 1e-5 rad) to the rule."""
    assert claims.agrees("zero", 1.0, 0.0) and not claims.agrees("zero", 1.5, 0.0)
    assert not claims.judge("7.z", "zero", 1.5, 0.0).reproduced
    assert claims.judge("7.z", "zero", 1e-5, 0.0, scale=1e-5).reproduced
    assert not claims.judge("7.z", "zero", 0.5, 0.0, scale=1e-5).reproduced


def test_the_ekf_figures_bands_are_inclusive():
    """Figs 16-17 reproduce with each fraction at 0.5 s within 3 (M_R) and 5 (L_r) points
    of the paper's, the band's edge included (the paper's fractions at 0 here, so that the
    edges are exact in floating point), and L_r settled by twice the paper's time."""
    from types import SimpleNamespace

    from sbr_codegen.studies.claims.rules import ekf_figure_reproduced

    p = SimpleNamespace(ekf_M_R_fraction_at_0_5s=0.0, ekf_L_r_fraction_at_0_5s=0.0,
                        ekf_convergence_time=1.0)
    assert ekf_figure_reproduced(p, 0.03, 0.05, None, 2.0)
    assert not ekf_figure_reproduced(p, 0.031, 0.05, None, 2.0)
    assert not ekf_figure_reproduced(p, 0.03, 0.051, None, 2.0)
    assert not ekf_figure_reproduced(p, 0.03, 0.05, None, 2.001)


def test_unknown_claim_kinds_are_refused():
    with pytest.raises(ValueError, match="unknown claim kind 'ratios'; known: ratio, "
                                         "remaining, zero, bound, bool$"):
        claims.agrees("ratios", 1.0, 1.0)


def _ours(esmc_fell=False, smc_fell=False, **rows):
    comparison = {k: 1.0 for k, _, _ in COMPARISON_ROWS}
    comparison["v_theta_difference_at_0.01s"] = 1.0
    comparison.update({k: v for k, v in rows.items() if k in comparison})
    return CaseResult({"ESMC": {"fell": esmc_fell, "v_theta_initial": rows.get("esmc_v0", 0.8)},
                       "SMC": {"fell": smc_fell, "v_theta_initial": rows.get("smc_v0", 9.8)}},
                      Paper(), comparison=comparison)


def _json(verdicts):
    return {k: v.to_json() for k, v in verdicts.items()}


def test_stability_claims():
    paper = Paper(smc_stable=False, esmc_stable=True)
    v = _json(cases.verdicts(paper, _ours(smc_fell=True)))
    assert v["smc_stable"] == {"paper": False, "ours": False, "verdict": "reproduced"}
    assert v["esmc_stable"] == {"paper": True, "ours": True, "verdict": "reproduced"}
    v = _json(cases.verdicts(paper, _ours(esmc_fell=True)))
    assert v["smc_stable"]["verdict"] == v["esmc_stable"]["verdict"] == "differs"
    assert (v["smc_stable"]["ours"], v["esmc_stable"]["ours"]) == (True, False)


def test_every_table_row_gets_a_verdict_from_its_own_number():
    """Each row with a paper claim is judged on its own value: one row at a time is moved
    outside the band, and only that row's verdict changes."""
    keys = [k for k, _, _ in COMPARISON_ROWS]
    paper = Paper(**{k: 1.0 for k in keys}, v_theta_difference_at_0_01s=1.0,
                  esmc_v_theta_initial=0.8, smc_v_theta_initial=9.8)
    base = _json(cases.verdicts(paper, _ours()))
    judged = [*keys, "v_theta_difference_at_0_01s", "esmc_v_theta_initial",
              "smc_v_theta_initial"]
    assert {k: base[k]["verdict"] for k in judged} == dict.fromkeys(judged, "reproduced")
    for key in keys:
        v = _json(cases.verdicts(paper, _ours(**{key: 2.5})))
        assert v[key] == {"paper": 1.0, "ours": 2.5, "verdict": "differs"}
        assert all(v[k]["verdict"] == "reproduced" for k in judged if k != key)
    v = _json(cases.verdicts(paper, _ours(**{"v_theta_difference_at_0.01s": 0.4})))
    assert v["v_theta_difference_at_0_01s"]["verdict"] == "differs"
    v = _json(cases.verdicts(paper, _ours(esmc_v0=0.3, smc_v0=19.0)))
    assert v["esmc_v_theta_initial"] == {"paper": 0.8, "ours": 0.3, "verdict": "differs"}
    assert v["smc_v_theta_initial"] == {"paper": 9.8, "ours": 19.0, "verdict": "reproduced"}


def test_rows_without_a_claim_get_no_verdict():
    v = _json(cases.verdicts(Paper(max_delta_difference=1.0), _ours()))
    assert list(v) == ["max_delta_difference"]


@pytest.mark.parametrize("fell", ["ESMC", "SMC"])
def test_a_fall_is_noted_on_differing_rows_only(fell):
    paper = Paper(max_theta_p_difference=1.0, max_delta_difference=1.0, smc_stable=True)
    v = _json(cases.verdicts(paper, _ours(esmc_fell=fell == "ESMC", smc_fell=fell == "SMC",
                                    max_theta_p_difference=10.0)))
    assert v["max_theta_p_difference"]["note"].startswith("a run fell")
    assert "note" not in v["max_delta_difference"]  # reproduced: nothing to excuse
    assert "note" not in v["smc_stable"]  # a stability verdict needs no excuse
    assert cases.verdicts(paper, _ours(max_theta_p_difference=10.0))[
        "max_theta_p_difference"].note is None  # nothing fell


UPPER = Paper(ekf_M_R_fraction_at_0_5s=0.96, ekf_L_r_fraction_at_0_5s=0.866,
              ekf_convergence_time=3.3)
LOWER = Paper(ekf_convergence_time=2.0)


def _ekf(f_m=0.96, f_l=0.866, t_m=1.0, t_l=3.3):
    return {"M_R": {"fraction_at_0.5s": f_m, "time_within_1pct": t_m},
            "L_r": {"fraction_at_0.5s": f_l, "time_within_1pct": t_l}}


@pytest.mark.parametrize("result,verdict", [
    (_ekf(), "reproduced"),
    (_ekf(f_m=0.9899), "reproduced"), (_ekf(f_m=0.9301), "reproduced"),  # 3 points either way
    (_ekf(f_m=0.9901), "differs"), (_ekf(f_m=0.9299), "differs"),
    (_ekf(f_l=0.9159), "reproduced"), (_ekf(f_l=0.8161), "reproduced"),  # 5 points
    (_ekf(f_l=0.9161), "differs"), (_ekf(f_l=0.8159), "differs"),
    (_ekf(t_l=6.6), "reproduced"), (_ekf(t_l=6.61), "differs"),       # by twice 3.3 s
    (_ekf(t_l=None), "differs"), (_ekf(f_m=None), "differs"), (_ekf(f_l=None), "differs"),
])
def test_ekf_verdict_at_the_upper_limit(result, verdict):
    out = cases.ekf_verdicts(UPPER, result, _ekf())
    assert out["default"]["verdict"] == verdict
    assert out["alternative"]["verdict"] == "reproduced"
    assert out["default"] == {"fraction_M_R": result["M_R"]["fraction_at_0.5s"],
                              "fraction_L_r": result["L_r"]["fraction_at_0.5s"],
                              "time_M_R": result["M_R"]["time_within_1pct"],
                              "time_L_r": result["L_r"]["time_within_1pct"],
                              "verdict": verdict}


@pytest.mark.parametrize("t_m,verdict", [(2.0, "reproduced"), (1.0, "reproduced"),
                                         (4.0, "reproduced"), (0.99, "differs"),
                                         (4.01, "differs"), (None, "differs")])
def test_ekf_verdict_at_the_lower_limit(t_m, verdict):
    out = cases.ekf_verdicts(LOWER, _ekf(t_m=t_m, f_m=None, f_l=None, t_l=None), _ekf())
    assert out["default"]["verdict"] == verdict


def test_ekf_convergence_of_a_constructed_run():
    """An estimate that closes its error exponentially (time constant 0.25 s)."""
    t = np.arange(3001) * 1e-3
    sc = load_case(1)
    est = np.c_[200 - 120 * np.exp(-t / 0.25), 3.0 - 1.2 * np.exp(-t / 0.25)]
    run = sim.Run("ESMC", t, np.zeros((3001, 6)), np.zeros((3000, 2)), np.zeros((3000, 2)),
                  est, np.zeros((3000, 6)), None)
    out = cases.ekf_convergence(run, sc)
    # at 0.5 s: 1 - (initial error / truth) e^-2
    assert out["M_R"]["truth"] == 200.0 and out["L_r"]["truth"] == 3.0
    assert out["M_R"]["initial"] == 80.0 and out["L_r"]["initial"] == pytest.approx(1.8)
    assert out["M_R"]["fraction_at_0.5s"] == pytest.approx(1 - 0.6 * np.exp(-2), rel=1e-6)
    assert out["L_r"]["fraction_at_0.5s"] == pytest.approx(1 - 0.4 * np.exp(-2), rel=1e-6)
    # within 1 % of the truth once 0.6 e^(-t/0.25) <= 0.01: t = 0.25 ln 60 (one step late)
    assert out["M_R"]["time_within_1pct"] == pytest.approx(0.25 * np.log(60), abs=1e-3)
    assert out["M_R"]["final_error"] == pytest.approx(-120 * np.exp(-12), rel=1e-9)


def test_table7_row_pairs_each_paper_number_with_ours():
    paper = Paper(table7_initial_tilt=0.0, table7_max_deflection=1.9e-4, table7_ss_error=1e-5,
                  table7_settling_time=2.0, table7_v_initial=0.8, table7_v_max=1.1)
    sc = load_case(1)
    ours = CaseResult({"ESMC": {"max_abs_theta_after_skip": 1.0, "steady_state_error": 2.0,
                                "settling_time": 3.0, "v_theta_initial": 4.0,
                                "max_abs_v_theta": 5.0}}, paper)
    rows = cases.table7_row(sc, ours)
    assert [(p, o) for _, p, o in rows] == [(0.0, sc.x0[0]), (1.9e-4, 1.0), (1e-5, 2.0),
                                            (2.0, 3.0), (0.8, 4.0), (1.1, 5.0)]
    assert [label.split(" [")[0] for label, _, _ in rows] == [
        "initial tilt", "max deflection", "steady-state error", "settling time",
        "initial control", "maximum control"]


def test_rider_geometry_follows_eqs_26_and_27():
    """Fig 28: L (Eq 27) and J_r (Eq 26) at +10 % steps, against the equations by hand."""
    from sbr_codegen.runtime import compiled as g

    nominal = dict(zip(g.PARAM_NAMES, g.NOMINAL, strict=True))
    geo = reproduction.rider_geometry()
    steps = np.arange(11) * 0.1
    np.testing.assert_allclose(geo["steps"], steps)

    def L(m_r, l_r):
        return (nominal["M_V"] * nominal["h"] / 2 + m_r * nominal["c_R"] * l_r) / (
            m_r + nominal["M_V"])

    m0, l0 = nominal["M_R"], nominal["L_r"]
    np.testing.assert_allclose(geo["L_vs_L_r"], L(m0, l0 * (1 + steps)), rtol=1e-14)
    np.testing.assert_allclose(geo["L_vs_M_R"], L(m0 * (1 + steps), l0), rtol=1e-14)
    np.testing.assert_allclose(geo["J_r_vs_L_r"], m0 * (l0 * (1 + steps)) ** 2 / 3, rtol=1e-14)
    np.testing.assert_allclose(geo["J_r_vs_M_R"], m0 * (1 + steps) * l0**2 / 3, rtol=1e-14)


def test_a_bad_paper_table_is_refused_with_what_is_allowed():
    """A [paper] key of the wrong type is refused naming what it must be (a number, the
    paper's value); an unknown key, listing every known key of the Paper model."""
    import dataclasses
    from types import SimpleNamespace

    from sbr_codegen.runtime.scenario import ScenarioError

    with pytest.raises(ScenarioError, match=r"^c\.toml: paper\.max_delta_difference = 'yes' "
                                            r"is not allowed; expected a number \(the paper's "
                                            r"value\)$"):
        claims.paper_of(SimpleNamespace(source="c.toml", paper={"max_delta_difference": "yes"}))
    known = ", ".join(f.name for f in dataclasses.fields(Paper))
    with pytest.raises(ScenarioError) as e:
        claims.paper_of(SimpleNamespace(source="c.toml", paper={"bogus": 1}))
    assert str(e.value) == f"c.toml: unknown key paper.bogus; known keys: {known}"


def test_fig29s_axes_hold_the_grid_and_the_papers_point():
    """The Fig 29 axes: the grid's values and the paper's point (120 kg, 2.7 m), sorted,
    each once."""
    m_r, l_r = claims.FIG29.axes(claims.paper_of(load_case(1)))
    assert m_r.tolist() == sorted({*claims.FIG29.M_R, 120.0})
    assert l_r.tolist() == sorted({*claims.FIG29.L_r, 2.7})


@pytest.mark.parametrize("model", ["paper", "lagrangian"])
def test_the_fig29_grid_is_on_the_plant_asked_for_with_the_papers_point(model):
    """`reproduce --model`: the Fig 29 sweep's scenario runs the plant asked for, over the
    duration given (the figure's own without one), its axes through the paper's point."""
    sc, mr, lr = reproduction._sensitivity_grid(2.5, model)
    assert sc.simulation.model == model and sc.simulation.duration == 2.5
    p = claims.paper_of(sc)
    assert p.fig29_smc_unstable_M_R in mr and p.fig29_smc_unstable_L_r in lr
    assert reproduction._sensitivity_grid(None, model)[0].simulation.duration == \
        claims.FIG29.duration


def test_the_fig29_sweep_runs_at_case_1s_low_pitch_gain():
    """Fig 29 is measured at case 1's K_theta (its TOML's [gains] tables, 2: the paper's low
    gains), not at another of its gains; the summary and the maps' meta say which."""
    import tomllib

    from sbr_codegen.runtime.scenario.overlays import case_path

    with case_path(claims.FIG29.case).open("rb") as f:
        gains = tomllib.load(f)["gains"]
    summary, grid = reproduction.sensitivity(0.5)  # short runs: the gains are what is read
    assert summary["K_theta"] == {c: gains[c]["K_theta"] for c in ("SMC", "ESMC")}
    assert grid["meta"]["k_theta"] == gains["SMC"]["K_theta"]
