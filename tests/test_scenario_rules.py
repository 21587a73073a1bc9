"""Every validation rule of the scenario loader, parametrised over the rules themselves.

The rules live on the fields of the section dataclasses (``runtime/scenario.py``); a new
field is tested here without a new line. What a rule must enforce is read from the words
it shows the user (``Rule.allowed``: "a voltage > 0 V", "a list of 8 variances >= 0",
"one of paper, lagrangian", "a symmetric positive-definite 8x8 matrix"), never from its
check, so a rule whose check is removed or loosened fails here: its words promise what
the loader no longer enforces.
"""

import json
import math
import re
import tomllib

import numpy as np
import pytest

from sbr_codegen.runtime import scenario
from sbr_codegen.runtime.scenario import ScenarioError, load, load_case
from sbr_codegen.studies.claims import paper_of
from tests.test_scenarios import BASE

RULES = [(section, key, rule) for section in scenario.SECTIONS
         for key, rule in scenario.rules(section).items()]
_BOUND = re.compile(r"(>=|>)\s*(-?\d+(?:\.\d+)?)")
_RANGE = re.compile(r"(?:from )?(-?[\d.e+-]+?)(?: to |-)(-?[\d.e+-]+)$")
_AT_MOST = re.compile(r"at most (\d+)")
#: rules across keys, tested in test_hardening and test_sensing: a duration is at least one
#: sampling period, so the shortest duration a duration rule accepts is probed with a
#: shorter period; a delay or lost readings need a set of real sensors.
REAL_SENSORS = 'sensor_set = "imu_encoders"\n'
CROSS = {("simulation", "duration"): "Ts = 1e-12\n", ("sensors", "delay"): REAL_SENSORS,
         ("sensors", "drop_kind"): REAL_SENSORS, ("sensors", "drop_rate"): REAL_SENSORS}


def toml(value) -> str:
    """A TOML literal (nan and inf included)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def _load(tmp_path, section: str, key: str, value):
    """Load BASE with ``section.key = value`` (replacing BASE's own line if it has one)."""
    line = f"{key} = {toml(value)}"
    line += "\n" + CROSS.get((section, key), "")
    if f"[{section}]\n" in BASE:
        text = re.sub(rf"^{key} = .*$", lambda _: line, BASE, count=1, flags=re.M)
    else:
        text = BASE + f"[{section}]\n{line}\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return load(path)


def _numbers(allowed: str, integer: bool) -> tuple[list, list]:
    """(accepted, rejected) numbers for the bounds the words state (none: any number)."""
    r = _RANGE.search(allowed)
    if r is not None:  # "from 1e-150 to 1e150", "2-500": both ends in, just outside out
        lo, hi = (int(v) if integer else float(v) for v in r.groups())
        if integer:
            return [lo, hi, (lo + hi) // 2], [lo - 1, hi + 1]
        outside = [v for v in (lo / 10, hi * 10, 0.0, -1.0, lo - 1.0) if not lo <= v <= hi]
        return [lo, hi, (lo + hi) / 2 if lo <= 0 else math.sqrt(lo * hi)], outside
    m = _BOUND.search(allowed)
    top = _AT_MOST.search(allowed)
    if top is not None:  # "an integer >= 1 (at most 2147483647)"
        ok, bad = _numbers(allowed[:top.start()], integer)
        return ok + [int(top.group(1))], bad + [int(top.group(1)) + 1]
    if m is None:
        return ([-1.5, 0.0, 1e6] if not integer else [-3, 0, 7]), []
    op, bound = m.group(1), float(m.group(2))
    if integer:
        b = int(bound)
        return ([b + 1, b + 5], [b]) if op == ">" else ([b, b + 5], [b - 1])
    eps = 1e-9 * max(1.0, abs(bound))
    return ([bound + eps, bound + 5.0], [bound, bound - 1.0]) if op == ">" else \
        ([bound, bound + 5.0], [bound - eps, bound - 1.0])


def probes(rule: scenario.Rule) -> tuple[list, list]:
    """Values the rule's words accept and values they reject."""
    text = rule.allowed
    if rule.kind == "number":
        ok, bad = _numbers(text, integer=False)
        return ok, bad + [math.nan, math.inf, -math.inf, "1.0", True, [1.0]]
    if rule.kind == "integer":
        ok, bad = _numbers(text, integer=True)
        return ok, bad + [2.5, float(ok[0]), True, "1"]
    if rule.kind == "names":
        known = text.split(" out of ")[1].split(", ")
        return [known[:1], known[::-1]], [[], ["no-such-" + known[0]], known[:1] * 2,
                                          known[0], [1]]
    if rule.kind == "flag":
        return [True, False], [1, 0, "true"]
    if rule.kind == "text":
        if text.startswith("one of "):
            choices = text.removeprefix("one of ").split(", ")
            return choices, ["no-such-" + choices[0], 1]
        n = int(re.search(r"at most (\d+)", text).group(1))
        return ["any text", "", "x" * n], [1, True, "x" * (n + 1), "two\nlines"]
    if rule.kind == "vector":
        n = rule.size
        assert f"list of {n} " in text
        ok, bad = _numbers(text, integer=False)
        return [[ok[0]] * n, [ok[1]] * n], [
            [ok[0]] * (n - 1), [ok[0]] * (n + 1), ok[0],
            *([ok[0]] * (n - 1) + [b] for b in bad),
            *([ok[0]] * (n - 1) + [v] for v in (math.nan, math.inf, "x"))]
    assert rule.kind == "matrix", rule.kind
    return _matrices(rule.size, semidefinite="semidefinite" in text)


def _matrices(n: int, semidefinite: bool) -> tuple[list, list]:
    eye = np.eye(n)
    rank_deficient = np.diag([0.0] + [1.0] * (n - 1))
    indefinite = np.diag([-1e-3] + [1.0] * (n - 1))
    skew = eye.copy()
    skew[0, 1] = 0.5  # not symmetric
    nan, inf = eye.copy(), eye.copy()
    nan[1, 1], inf[0, 0] = math.nan, math.inf
    ok = [eye, 2.0 * eye + 0.1 * (np.ones((n, n)))]  # full, with correlations
    bad = [indefinite, skew, nan, inf, np.eye(n - 1), np.eye(n + 1), 1.0, [1.0] * n]
    (ok if semidefinite else bad).append(rank_deficient)
    return [m.tolist() for m in ok], [m.tolist() if isinstance(m, np.ndarray) else m
                                      for m in bad]


def test_every_section_has_rules():
    assert {s for s, _, _ in RULES} == set(scenario.SECTIONS)
    assert len(RULES) >= 50


@pytest.mark.parametrize("section,key,rule", RULES, ids=[f"{s}.{k}" for s, k, _ in RULES])
def test_rule_enforces_what_it_says(tmp_path, section, key, rule):
    accepted, rejected = probes(rule)
    assert accepted and rejected
    for value in accepted:
        _load(tmp_path, section, key, value)  # no error
    for value in rejected:
        with pytest.raises(ScenarioError) as err:
            _load(tmp_path, section, key, value)
        msg = str(err.value)
        assert msg.startswith("bad.toml: ") and "\n" not in msg, msg
        assert f"{section}.{key}" in msg and f"expected {rule.allowed}" in msg, msg


def test_every_settable_key_is_validated_by_with_changes_too():
    sc = load_case(1)
    for section, key, rule in RULES:
        if section == "robot":  # set by with_robot: the wheel radius R is not the EKF's R
            _, rejected = probes(rule)
            with pytest.raises(ScenarioError, match=re.escape(f"robot.{key}")):
                sc.with_robot(**{key: rejected[0]})
            continue
        if key not in scenario.KEY_SECTION or section == "ekf":
            continue
        _, rejected = probes(rule)
        with pytest.raises(ScenarioError, match=re.escape(f"{section}.{key}")):
            sc.with_changes(**{key: rejected[0]})


def test_the_robot_section_follows_the_parameter_table():
    """[robot] has one key per constant of the manifest but the rider's, each with the
    table's unit and sign; a scenario's robot reaches the plant and the controllers'
    parameters, the rider only the plant's."""
    from sbr_codegen.runtime import manifest as m

    rules = scenario.rules("robot")
    assert list(rules) == [n for n in m.PARAM_NAMES if n not in m.ESTIMATED_NAMES]
    for n, unit, sign in zip(m.PARAM_NAMES, m.PARAM_UNITS, m.PARAM_SIGNS, strict=True):
        if n in rules:
            assert f"({unit})" in rules[n].allowed
            assert rules[n].check(0.0) is (sign != "positive")
            assert rules[n].check(-1.0) is (sign == "real")  # alpha_slope, theta_offset
    sc = load_case(1).with_robot(K_m=0.12)
    i, j = m.PARAM_NAMES.index("K_m"), m.PARAM_NAMES.index("M_R")
    assert sc.robot_params()[i] == sc.plant_params()[i] == 0.12
    assert sc.robot_params()[j] == m.NOMINAL[j] and sc.plant_params()[j] == sc.rider.M_R
    assert load_case(1).robot_params().tolist() == m.NOMINAL.tolist()


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, True, "2.0"])
def test_gains_must_be_numbers_above_zero(tmp_path, value):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("K_delta = 1.0", f"K_delta = {toml(value)}", 1))
    with pytest.raises(ScenarioError, match=r"gains\.ESMC\.K_delta = .* expected a number > 0"):
        load(path)


def test_smallest_gain_above_zero_is_accepted(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text(BASE.replace("K_delta = 1.0", "K_delta = 1e-12", 1))
    assert load(path).gains["ESMC"][2] == 1e-12


@pytest.mark.parametrize("gains", [[1.0, 1.0, 1.0], [1.0, 0.0, 1.0, 1.0], [1.0, -1, 1, 1],
                                   [1.0, math.nan, 1.0, 1.0], [math.inf, 1.0, 1.0, 1.0]])
def test_with_gains_refuses_what_the_loader_refuses(gains):
    with pytest.raises(ScenarioError, match="gains.SMC"):
        load_case(1).with_gains("SMC", gains)
    assert list(load_case(1).with_gains("SMC", [3.0, 1.0, 2.0, 1.0]).gains["SMC"]) == \
        [3.0, 1.0, 2.0, 1.0]


@pytest.mark.parametrize("n", range(1, 8))
def test_paper_claims_are_the_case_files_paper_table(n):
    """What a case says the paper reports is its file's [paper] table, key for key."""
    table = tomllib.loads(scenario.case_path(n).read_text())["paper"]
    assert dict(load_case(n).paper) == table
    assert paper_of(load_case(n)).claims() == table  # the studies' typed model of it
