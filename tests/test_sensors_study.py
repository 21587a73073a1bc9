"""`reproduce --sensors NAME` (studies/sensors.py, report/sensors_md.py) and `--sensors` on
simulate and sweep: a claim's fate by hand, the full state's rerun keeping every verdict
(its runs are the same runs), the robot's set read by every rerun case, strict JSON, the
report's counts, and an unknown set refused in one line with nothing written."""

import json
from types import SimpleNamespace

import pytest

from sbr_codegen.cli import main
from sbr_codegen.report import sensors_md
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies import sensors
from sbr_codegen.studies.claims import PAIR
from sbr_codegen.studies.reproduce.cases import run_scenario

DURATION = 2.0  # s: long enough for the EKF figures at 0.5 s and some claims to be judged


def _case(verdicts: dict[str, bool]) -> SimpleNamespace:
    """A case result with only what survival reads: verdicts and no EKF figures."""
    return SimpleNamespace(verdicts={k: SimpleNamespace(reproduced=v)
                                     for k, v in verdicts.items()}, ekf=None)


def test_each_claims_fate_by_hand():
    full = {1: _case({"a": True, "b": True, "c": False, "d": False, "e": True})}
    sensed = {1: _case({"a": True, "b": False, "c": True, "d": False})}  # e: not judged
    s = sensors.survival(full, sensed)
    assert s["cases"] == {1: {"a": "kept", "b": "lost", "c": "gained", "d": "neither"}}
    assert s["counts"] == {"kept": 1, "lost": 1, "gained": 1, "neither": 1}


@pytest.fixture(scope="module")
def scenarios():
    return {n: load_case(n).with_changes(duration=DURATION, controllers=list(PAIR))
            for n in (1, 5)}


@pytest.fixture(scope="module")
def full(scenarios):
    return {n: run_scenario(sc)[1] for n, sc in scenarios.items()}


def test_the_full_states_rerun_keeps_every_verdict(scenarios, full):
    again = sensors.rerun(sensors.with_sensors(scenarios, "full_state"))
    s = sensors.survival(full, again["cases"])
    assert s["counts"]["lost"] == s["counts"]["gained"] == 0
    assert sum(s["counts"].values()) == sum(len(r.verdicts) for r in full.values()) > 0
    for by in s["ekf"].values():  # the same runs: the same figures, exactly
        for figs in by.values():
            assert all(a == b for a, b in figs.values())


@pytest.fixture(scope="module")
def robot(scenarios):
    return sensors.rerun(sensors.with_sensors(scenarios, "imu_encoders"))


def test_the_robots_set_is_read_by_every_case(scenarios, robot):
    assert robot["sensor_set"] == robot["settings"]["sensors"]["sensor_set"] == "imu_encoders"
    assert set(robot["cases"]) == set(scenarios)
    for sc in sensors.with_sensors(scenarios, "imu_encoders").values():
        assert sc.sensors.sensor_set == "imu_encoders" and sc.simulation.controllers == PAIR


def test_the_json_is_strict_and_the_report_states_its_counts(full, robot):
    out = sensors.to_json(robot, full)
    text = json.dumps(out, allow_nan=False)  # strict: no NaN or Infinity
    c = json.loads(text)["survival"]["counts"]
    # each case's fates and ESMC's estimate figures, under the case's number as a string
    got, want = json.loads(text)["survival"], sensors.survival(full, robot["cases"])
    assert set(got["cases"]) == set(got["ekf"]) == {str(n) for n in full}
    for n in full:
        assert got["cases"][str(n)] == want["cases"][n]
        assert got["ekf"][str(n)] == {q: {f: list(v) for f, v in e.items()}
                                      for q, e in want["ekf"][n].items()}
    assert sum(c.values()) == sum(len(r.verdicts) for r in full.values())
    lines = sensors_md.section(robot, full)
    assert f"Of the {c['kept'] + c['lost']} claims reproduced with the full state, " \
           f"**{c['kept']} survive**" in "\n".join(lines)
    rows = [line for line in lines if line.startswith("| 1 |") or line.startswith("| 5 |")]
    assert len(rows) == 2 + 2 * 2  # one survival row per case, M_R and L_r per case
    assert sensors_md.section(None, full) == []


@pytest.mark.parametrize("command", [
    ["simulate", "--case", "1"], ["reproduce", "--cases", "1"],
    ["sweep", "--case", "1", "--mr", "0:100:2", "--lr", "1:2:2"]])
def test_an_unknown_set_is_refused_in_one_line_with_nothing_written(tmp_path, capsys,
                                                                     command):
    out = tmp_path / "out"
    assert main([*command, "--out", str(out), "--sensors", "no_such_set"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no_such_set" in err
    assert "full_state" in err and "imu_encoders" in err  # the known sets named
    assert not out.exists()


def test_reproduce_with_the_robots_sensors_end_to_end(tmp_path):
    out = tmp_path / "res"
    assert main(["reproduce", "--out", str(out), "--cases", "1", "--duration", "1.0",
                 "--jobs", "1", "--sensors", "imu_encoders"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["sensors"]["sensor_set"] == "imu_encoders"
    assert set(s["sensors"]["cases"]) == {"1"}
    assert "## With the robot's sensors (`imu_encoders`)" in (out / "report.md").read_text()
