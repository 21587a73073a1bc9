"""Classification of the paper's claims after a calibration (studies/calibration/classify.py):
the three classes on claims measured under the default and the calibrated settings, and the
evidence given for a stability verdict no setting reproduces (a scan over the box, the
linearised poles for SMC), worded for what the paper claims."""

import dataclasses
from types import SimpleNamespace

import pytest

from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.calibration import classify as K
from sbr_codegen.studies.calibration import open_settings as O
from sbr_codegen.studies.calibration.calibrate import CASES
from sbr_codegen.studies.claims.catalog import claims_of

DURATION = 2.0  # s: short runs (case 1's SMC, which falls at ~6.9 s, then stands: a contradiction)


@pytest.fixture(scope="module")
def short():
    return {n: load_case(n).with_changes(duration=DURATION) for n in CASES}


def _fit(start, values, rows):
    """The parts of a calibrate.Fit that classify reads (no undetermined setting: the
    fitted region is the calibrated point alone)."""
    return SimpleNamespace(start=start, values=values, rows=tuple(rows), undetermined=(),
                           active=(), region=())


def test_the_three_classes_and_their_evidence(short):
    """From a start at a yaw amplitude of 0.3 rad to the calibrated 0.1 rad (the default):
    case 3's delta row (0.040 there, 0.0134 here, paper 0.012) disagrees at the start and
    agrees at the calibrated point: *explained* by an open setting; case 4's initial SMC
    voltage agrees at both: *reproduced*; case 5's delta row against a paper number of 0.05
    (ours 0.034, then 0.0114) agrees only at the start: a *contradiction*, with the range
    ours takes and the note that only the start reproduced it; case 1's "SMC falls" (it
    stands over these 2 s runs) is a contradiction whose evidence is a scan of runs over
    the box, worded for a claim that the robot falls."""
    all_claims = claims_of(short)
    claims = {k: all_claims[k] for k in ("3.max_delta_difference", "4.smc_v_theta_initial",
                                         "1.smc_stable")}
    claims["5.max_delta_difference"] = dataclasses.replace(
        all_claims["5.max_delta_difference"], paper=0.05)
    values = O.setting_values(short[1])
    assert values["delta_amplitude"] == 0.1 and claims["1.smc_stable"].paper is False
    out, evidence = K.classify(_fit(dict(values, delta_amplitude=0.3), values,
                                    ["3.max_delta_difference"]), claims, short)
    by = {c.key: c for c in out}
    assert {k: c.klass for k, c in by.items()} == {
        "3.max_delta_difference": "explained", "4.smc_v_theta_initial": "reproduced",
        "5.max_delta_difference": "contradiction", "1.smc_stable": "contradiction"}
    assert by["3.max_delta_difference"].changed and by["3.max_delta_difference"].fitted
    assert by["3.max_delta_difference"].evidence == ""
    assert not by["4.smc_v_theta_initial"].changed and not by["4.smc_v_theta_initial"].fitted
    five = by["5.max_delta_difference"].evidence
    assert five.startswith("ours between 0.0114 and 0.0114 over the 1 evaluated points")
    assert five.endswith("(paper 0.05); reproduced under the defaults, but by no setting "
                         "that fits the fitted rows")
    scan = evidence["scans"]["1.smc_stable"]
    assert scan["upright"] != scan["fell"]  # the count shown tells the two apart
    assert by["1.smc_stable"].evidence.startswith(
        f"SMC stayed upright in {scan['upright']} of {scan['runs']} runs over Ts ")
    assert by["1.smc_stable"].evidence.endswith(f"({scan['fell']} fell)")
    assert "pole outside" not in by["1.smc_stable"].evidence  # only for "SMC stands"
    assert len(evidence["poles"]["1.smc_stable"]) == len(scan["Ts"])


def test_the_stability_scan_covers_the_box_and_both_signs_of_the_initial_state(short):
    """Five sampling times over the box, the yaw amplitude at both ends of its box, and the
    initial state scaled by factors from -10 to 10 that come in pairs of opposite sign
    (each distance from upright tried on both sides): every combination one run."""
    scan = K.stability_scan(short[1], "SMC", O.setting_values(short[1]))
    scales = scan["x0_scales"]
    assert sorted(scales) == sorted(-s for s in scales) and 0.0 not in scales
    assert (min(scales), max(scales)) == (-10.0, 10.0) and 1.0 in scales
    assert scan["Ts"][0] == O.SETTINGS["Ts"].lo and scan["Ts"][-1] == pytest.approx(
        O.SETTINGS["Ts"].hi)
    assert scan["delta_amplitudes"] == [O.SETTINGS["delta_amplitude"].lo,
                                        O.SETTINGS["delta_amplitude"].hi]
    assert scan["runs"] == len(scan["Ts"]) * len(scales) * 2 == scan["fell"] + scan["upright"]


@pytest.mark.parametrize("growth, pole_sentence", [(0.5, True), (-0.1, False)])
def test_a_claim_that_smc_stands_cites_the_poles_when_every_ts_grows(
        short, monkeypatch, growth, pole_sentence):
    """For a claim that SMC stands, the evidence counts the runs that fell (and those
    upright) and adds the linearised pole's sentence exactly when the pole grows (growth
    > 0, however slowly) at every sampling time scanned: here one Ts at ``growth``."""
    poles = iter([1.0, 2.0, growth, 3.0, 4.0])
    monkeypatch.setattr(K, "linear_growth", lambda sc, ctrl, T: {
        "Ts": T, "abs_lambda": 1.0, "growth_per_s": next(poles)})
    c = dataclasses.replace(claims_of(short)["4.smc_stable"], paper=True)
    evidence = {"runs": 0, "scans": {}, "poles": {}}
    text = K._stability_evidence(c, short, O.setting_values(short[4]), evidence, 2)
    scan = evidence["scans"]["4.smc_stable"]
    assert text.startswith(f"SMC fell in {scan['fell']} of {scan['runs']} runs over Ts ")
    assert f"({scan['upright']} upright)" in text and evidence["runs"] == scan["runs"]
    assert ("a pole outside the unit circle at every Ts scanned "
            f"(growth {growth:.3g}-4 /s)" in text) is pole_sentence
