"""Table 7 measured (``studies/reproduce/table7.py``): who beats ESMC on constructed
numbers (ties, the floor, falls), and the table of a short case 4 against independent
paths (the full payload grid of ``sweep``, the saturated runs simulated again)."""

from pathlib import Path

import pytest

from sbr_codegen.runtime import limits, sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.claims import paper_of
from sbr_codegen.studies.reproduce import cases, sweep, table7


@pytest.mark.parametrize("a,b,higher,better", [
    (1.0, 1.0, False, False),
    (0.94, 1.0, False, True), (0.96, 1.0, False, False),    # 5 % of the larger is a tie
    (-0.94, 1.0, False, True),                              # magnitudes compare
    (1.0, 0.94, True, True), (1.0, 0.96, True, False),      # higher is better
    (0.0, 5e-10, False, False), (0.0, 2e-9, False, True),   # below 1e-9 apart: a tie
    (None, 1.0, False, False), (None, None, False, False),  # a fall is never better
    (1.0, None, False, True), (0.0, None, True, True),      # ... than anything that stood
])
def test_better_means_by_more_than_a_tie(a, b, higher, better):
    assert table7._better(a, b, higher) is better


def _rows(esmc: float, smc: float, lqr: float) -> dict:
    row = {"payload_held": 0.5, **{k: 1.0 for k, _ in table7.METRICS}}
    return {c: {mode: {**row, "settling_time": v, "payload_held": 1.0 - v / 10}
                for mode in table7.MODES}
            for c, v in (("ESMC", esmc), ("SMC", smc), ("LQR", lqr))}


def test_esmc_standing_names_who_beats_esmc_per_mode_and_metric():
    """Settling time 2 s for ESMC, 1 s for SMC, 2.05 s for LQR: SMC beats ESMC on it (and
    on the payload, 0.9 held against 0.8), LQR ties; every other metric is a tie."""
    out = table7.esmc_standing(_rows(2.0, 1.0, 2.05))
    keys = ["payload_held", *(k for k, _ in table7.METRICS)]
    assert [(r["mode"], r["metric"]) for r in out] == [(m, k) for m in table7.MODES
                                                       for k in keys]
    by = {(r["mode"], r["metric"]): r for r in out}
    for mode in table7.MODES:
        settle, held = by[mode, "settling_time"], by[mode, "payload_held"]
        assert settle["better"] == {"SMC": 1.0} and settle["esmc_wins"] is False
        assert settle["ESMC"] == 2.0 and settle["label"] == "settling time [s]"
        assert held["better"] == {"SMC": 0.9} and held["label"] == "payload range held"
        assert by[mode, "chattering"] == {"mode": mode, "metric": "chattering",
                                          "label": "chattering [V/s]", "ESMC": 1.0,
                                          "better": {}, "esmc_wins": True}


def test_the_quoted_rows_are_the_tsv_without_its_comments():
    """The header row, then one row per earlier technique, each as wide as the header."""
    columns, rows = table7.QUOTED_COLUMNS, table7.QUOTED
    text = (Path(table7.__file__).with_name("table7_quoted.tsv")).read_text("utf-8")
    lines = [ln.split("\t") for ln in text.splitlines() if not ln.startswith("#")]
    assert columns == tuple(lines[0]) and columns[:2] == ("technique", "payload")
    assert rows == tuple(map(tuple, lines[1:]))
    assert len(columns) > 1 and len(rows) > 1 and not columns[0].startswith("#")
    assert all(len(r) == len(columns) and not r[0].startswith("#") for r in rows)


#: Case 4 at Ts = 10 ms over 3 s: the unsaturated SMC falls at two payload points, nothing
#: falls saturated, so the two modes and the two controllers differ.
SHORT = load_case(table7.CASE).with_changes(duration=3.0, Ts=0.01)


@pytest.fixture(scope="module")
def measured():
    results = {table7.CASE: cases.run_scenario(SHORT)[1]}
    calls = []
    runs = table7.run({table7.CASE: SHORT}, threads=1,
                      progress=lambda done, at_most: calls.append((done, at_most)))
    return results, runs, calls, table7.measure({table7.CASE: SHORT}, results,
                                                     runs=runs)


def test_the_payload_held_is_the_full_grids_fraction_standing(measured):
    """Per mode and controller the fraction is that of the full payload grid (every
    point run by ``sweep``), and the runs counted are those the bisection made."""
    _, runs, _, t7 = measured
    saturated = SHORT.with_changes(saturation=True, v_max=table7.SATURATED_V_MAX)
    held = {}
    for mode, sc in (("unsaturated", SHORT), ("saturated", saturated)):
        full = sweep.sweep(sc, table7.PAYLOAD_M_R, table7.PAYLOAD_L_R, {})
        held[mode] = {c: 1.0 - full[f"{c}_fell"].mean() for c in SHORT.simulation.controllers}
    assert runs.held == held
    assert held["unsaturated"]["SMC"] < 1.0 == held["saturated"]["SMC"]  # the case says so
    assert 0 < runs.payload_runs < 2 * 2 * table7.PAYLOAD_M_R.size * table7.PAYLOAD_L_R.size
    assert t7["payload_grid"] == {"M_R": list(table7.PAYLOAD_M_R),
                                  "L_r": list(table7.PAYLOAD_L_R), "duration": 3.0,
                                  "runs": runs.payload_runs}
    for c in SHORT.simulation.controllers:
        for mode in table7.MODES:
            assert t7["rows"][c][mode]["payload_held"] == held[mode][c]


def test_each_row_holds_the_cases_run_and_the_saturated_run(measured):
    results, runs, calls, t7 = measured
    saturated = SHORT.with_changes(saturation=True, v_max=table7.SATURATED_V_MAX)
    keys = ["fell", "fell_at", *(k for k, _ in table7.METRICS)]
    for c in ("ESMC", "SMC"):
        again = cases.controller_metrics(sim.simulate(saturated, c), saturated)
        assert runs.saturated[c] == again
        row = t7["rows"][c]
        assert set(row["unsaturated"]) == set(row["saturated"]) == {*keys, "payload_held"}
        assert all(row["unsaturated"][k] == results[table7.CASE].metrics[c][k] for k in keys)
        assert all(row["saturated"][k] == again[k] for k in keys)
    # progress(done, at_most) after each saturated run, last of all (one argument list
    # with the payload sweeps' rounds)
    n = len(SHORT.simulation.controllers)
    assert calls[-n:] == [(i, n) for i in range(1, n + 1)]
    assert all(0 < done <= at_most for done, at_most in calls)


def test_the_table_states_its_case_gains_clip_and_the_papers_row(measured):
    results, _, _, t7 = measured
    assert t7["case"] == 4 and t7["rider"] == {"M_R": 200.0, "L_r": 3.0}
    assert t7["K_theta"] == {"ESMC": 2.0, "SMC": 50.0}  # as case4.toml sets them
    assert t7["v_max_saturated"] == table7.SATURATED_V_MAX == 3.3
    paper = {label: p for label, p, _ in cases.table7_row(SHORT, results[table7.CASE])}
    assert t7["paper_proposed"] == {**paper,
                                    "undershoot [rad]": paper_of(SHORT).table7_undershoot}
    assert t7["quoted"] == table7.QUOTED
    assert t7["esmc_standing"] == table7.esmc_standing(t7["rows"])


def test_without_case_4_there_is_no_table():
    other = {1: load_case(1)}
    assert table7.run(other) is None and table7.measure(other, {}) is None
    assert table7.work(other) == limits.NOTHING


def test_the_work_estimate_counts_the_saturated_runs_and_two_payload_grids():
    """Case 4 at its 60 s: two controllers' saturated runs (one kept at a time) and two
    payload grids of 24 points each at 10 s."""
    sc = load_case(table7.CASE)
    w = table7.work({table7.CASE: sc})
    periods = limits.periods(sc)
    payload = limits.periods(sc.with_changes(duration=table7.PAYLOAD_DURATION))
    n = table7.PAYLOAD_M_R.size * table7.PAYLOAD_L_R.size
    assert w.what == "Table 7" and w.steps_per_run == periods
    assert w.steps == 2 * periods + 2 * 2 * n * payload
    assert w.grid_points == n


def test_without_its_runs_the_table_runs_them(measured):
    results, _, _, t7 = measured
    assert table7.measure({table7.CASE: SHORT}, results) == t7
