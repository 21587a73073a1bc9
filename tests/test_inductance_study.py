"""The inductance study (studies/inductance.py, `sbr-codegen inductance`): its bracket is
what independent runs at its ends show, and the command refuses bad usage in one line."""

import json

import pytest

from sbr_codegen.cli import main
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.plants import inductance as plant
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies import inductance

#: 10 s of case 4 (the upper limit): ESMC holds at L_i = 0, LQR too within 10 s.
SC = load_case(inductance.CASE).with_changes(duration=10.0)


def _fell_at(L_i: float, controller: str):
    return sim.simulate(SC.with_changes(model=plant.MODEL).with_robot(L_i=L_i),
                        controller).fell_at


@pytest.fixture(scope="module")
def result():
    return inductance.compute(SC, ("ESMC", "LQR"), rel_width=0.05, n_threads=2)


def test_the_bracket_holds_below_and_falls_above(result):
    for t in result["thresholds"]:
        lo, hi = t["largest_holding"], t["smallest_falling"]
        assert t["holds_at_zero"] and t["monotone"] and 0 < lo < hi <= lo * 1.05
        assert _fell_at(lo, t["controller"]) is None
        assert _fell_at(hi, t["controller"]) == t["fell_at"] is not None
        assert t["tau_over_Ts"]["largest_holding"] == pytest.approx(
            lo / result["r"] / result["Ts"], rel=1e-15)
        # the grid: 0 and tenfold steps from tau = Ts / 10, holding up to the bracket
        grid = [L for L, _ in t["grid"]]
        assert grid == inductance.grid(SC)
        assert all((f is None) == (L <= lo) for L, f in t["grid"])


def test_a_controller_that_falls_on_the_papers_model_has_no_threshold():
    sc = load_case(1).with_changes(duration=10.0)  # SMC at K_theta = 2 falls at 6.92 s
    t = inductance.threshold(sc, "SMC")
    assert not t.holds_at_zero and t.largest_holding is None and t.smallest_falling is None
    assert t.fell_at == sim.simulate(sc, "SMC").fell_at


def test_the_command_prints_strict_json(capsys):
    assert main(["inductance", "--controllers", "ESMC", "--duration", "2",
                 "--rel-width", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out, parse_constant=pytest.fail)
    assert [t["controller"] for t in out["thresholds"]] == ["ESMC"]


@pytest.mark.parametrize("argv, words", [
    (["--rel-width", "0"], "--rel-width: '0' is not allowed"),
    (["--rel-width", "nan"], "--rel-width: 'nan' is not allowed"),
    (["--controllers", "PD"], "--controllers"),
    (["--duration", "-1"], "--duration"),
    (["--case", "9"], "--case"),
])
def test_bad_usage_is_one_line_and_exit_2(capsys, argv, words):
    assert main(["inductance", *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err


def test_the_default_bracket_is_the_commands_one_percent():
    """compute's own default width is the command's --rel-width default (1 %), and the
    bracket it returns is that narrow."""
    out = inductance.compute(SC.with_changes(duration=2.0), ("ESMC",), n_threads=1)
    assert out["rel_width"] == 0.01
    (t,) = out["thresholds"]
    assert t["largest_holding"] < t["smallest_falling"] <= t["largest_holding"] * 1.01


def test_runs_counts_every_closed_loop_run(monkeypatch):
    """``runs``: the grid's runs and each bisection step's, as many as were made."""
    made = []
    real = inductance._fell_at
    monkeypatch.setattr(inductance, "_fell_at", lambda *a: made.append(a) or real(*a))
    t = inductance.threshold(SC.with_changes(duration=2.0), "ESMC", rel_width=0.05)
    assert t.largest_holding is not None  # a bracket was bisected, not only the grid run
    assert t.runs == len(made) > len(t.grid)
