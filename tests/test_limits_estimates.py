"""The work estimates of ``runtime/limits.py`` on numbers worked out by hand from its
docstring: a run of n = round(duration / Ts) periods costs n periods and
n (substeps + ekf_substeps) RK4 steps, keeps 600 B a period when it holds its series,
and its input signals take 8 bytes x (6 + 6 noise + 3 disturbance) a period; parts that
run one after another add their work and hold the largest part's memory."""

import math

import pytest

from sbr_codegen.runtime import limits, sim
from sbr_codegen.runtime.limits import Work
from sbr_codegen.runtime.scenario import Limits, ScenarioError, load_case

#: 2 s at Ts = 1 ms: 2000 periods, 3 + 2 = 5 RK4 steps each.
SC = load_case(1).with_changes(duration=2.0, substeps=3, ekf_substeps=2)
N = 2000
LIM = Limits(max_steps_per_run=100, max_substeps_per_run=1000, max_steps_per_command=10_000,
             max_memory_gb=1.0, max_grid_points=10)


def test_a_run_counts_its_periods_and_rk4_steps():
    w = limits.runs(SC, 3, kept=2)
    assert w.what == ("3 runs of simulation.duration = 2 s at Ts = 0.001 s "
                      "(2e+03 periods, 3 + 2 substeps)")
    assert (w.steps_per_run, w.substeps_per_run, w.steps, w.substeps) == \
        (N, 5 * N, 3 * N, 15 * N)
    assert w.peak_bytes == N * 8 * 6 + 2 * N * 600 and w.grid_points == 0
    assert limits.runs(SC, 1).what.startswith("1 run of simulation.duration = 2 s")
    assert limits.runs(SC, 1).peak_bytes == N * 8 * 6  # a summary keeps no series
    assert limits.runs(SC, 2, what="two runs").what == "two runs"


def test_periods_are_the_scenarios_steps_and_never_overflow():
    assert limits.periods(SC) == SC.n_steps == N
    huge = SC.with_changes(Ts=1e-300, duration=1e300)  # 1e600 periods
    assert limits.periods(huge) == math.inf
    assert "(more than 1e308 periods, " in limits.runs(huge, 1).what


@pytest.mark.parametrize("changes,per_period", [
    ({}, 6),                                                          # the reference only
    ({"noise_std": [0, 0, 0, 0, 0, 1e-3]}, 12),                       # + noise
    ({"disturbance_f_dl": 5.0, "disturbance_duration": 0.1}, 9),      # + disturbance
    ({"disturbance_f_dp": -1.0, "disturbance_duration": 0.1,
      "noise_std": [1e-3] * 6}, 15),                                  # both
    ({"disturbance_f_dr": 5.0, "disturbance_duration": 0.0}, 6),      # a pulse of no length
    ({"disturbance_duration": 0.1}, 6),                               # a pulse of no force
])
def test_signal_memory_is_what_the_run_allocates(changes, per_period):
    sc = SC.with_changes(**changes)
    assert limits.signal_bytes(sc) == N * 8 * per_period
    allocated = sum(a.nbytes for a in sim.run_signals(sc).values() if a is not None)
    assert allocated - limits.signal_bytes(sc) in (0, 8 * 6)  # the noise has n + 1 rows


def test_a_grid_runs_every_controller_at_every_point():
    w = limits.grid(SC, 1_234, "a sweep")
    assert w.what == "a sweep (1,234 points x 2 controllers, 2e+03 periods each)"
    assert (w.steps_per_run, w.substeps_per_run, w.steps, w.substeps) == \
        (N, 5 * N, 2 * 1_234 * N, 2 * 1_234 * 5 * N)
    assert w.peak_bytes == N * 8 * 6 + 1_234 * 2000 and w.grid_points == 1_234


def test_a_pass_over_a_log_counts_its_rows_as_periods():
    """A replay's EKF pass (a row is a period of ekf_substeps = 2 RK4 steps) over a log of
    5,000 rows x 9 columns, four passes one after another (a fit): the periods and RK4
    steps of one pass, of all four, and the log's cells (150 B) and a pass' rows (1100 B)."""
    w = limits.log_pass(SC, 5_000, 9, passes=4)
    assert w.what == "4 EKF passes over a log of 5e+03 rows (2 substeps a row)"
    assert (w.steps_per_run, w.substeps_per_run, w.steps, w.substeps) == \
        (5_000, 10_000, 20_000, 40_000)
    assert w.peak_bytes == 5_000 * (9 * 150 + 1100) and w.grid_points == 0
    assert limits.log_pass(SC, 3, 9).what == "1 EKF pass over a log of 3 rows (2 substeps a row)"


def test_parts_in_sequence_add_their_work_and_hold_the_largest_memory():
    a = Work("a", 10, 50, 30, 150, 1e6, 3)
    b = Work("b", 20, 40, 20, 100, 5e5, 7)
    assert limits.combine("both", a, b) == Work("both", 20, 50, 50, 250, 1e6, 7)
    assert limits.combine("one", limits.NOTHING, a) == Work("one", 10, 50, 30, 150, 1e6, 3)


def test_work_at_every_limit_is_allowed():
    assert limits.excess(Work("w", 100, 1000, 10_000, 0, 1e9, 10), LIM) == []
    # a GB is 10^9 bytes: one byte more is over
    assert limits.excess(Work("w", 100, 1000, 10_000, 0, 1e9 + 1, 10), LIM) == [
        "1 GB of memory (limit 1 GB, [limits] max_memory_gb)"]


def test_each_limit_exceeded_is_named_with_the_estimate():
    # compute: 10,001 periods at 1.4 us and 2e6 RK4 steps at 0.17 us (the bench's costs
    # in limits.py) are 0.014 s + 0.34 s
    over = limits.excess(Work("w", 101, 1001, 10_001, 2e6, 1.5e9, 11), LIM)
    assert over == [
        "11 grid points (limit 10, [limits] max_grid_points)",
        "101 periods per run (limit 100, [limits] max_steps_per_run)",
        "1e+03 RK4 steps per run (limit 1e+03, [limits] max_substeps_per_run)",
        "1e+04 periods in all (about 0.35 s of compute on one core) "
        "(limit 1e+04, [limits] max_steps_per_command)",
        "1.5 GB of memory (limit 1 GB, [limits] max_memory_gb)"]


def test_an_infinite_estimate_exceeds_every_limit():
    inf = math.inf
    over = limits.excess(Work("w", inf, inf, inf, inf, inf, 0), LIM)
    assert over[0].startswith("more than 1e308 periods per run (limit 100")
    assert over[2].startswith("more than 1e308 periods in all (about forever of compute")
    assert over[3] == "more than 1e308 bytes of memory (limit 1 GB, [limits] max_memory_gb)"


@pytest.mark.parametrize("size,text", [
    (0.0, "0 kB"), (5e5, "500 kB"), (9.99e5, "999 kB"), (1e6, "1 MB"), (2.5e8, "250 MB"),
    (1e9, "1 GB"), (999e9, "999 GB"), (1e12, "1 TB"), (3e15, "3e+03 TB")])
def test_memory_is_shown_in_the_largest_unit_it_fills(size, text):
    assert limits._size(size) == text


@pytest.mark.parametrize("seconds,text", [
    (0.5, "0.5 s"), (59.0, "59 s"), (60.0, "1 min"), (90.0, "1.5 min"), (3600.0, "1 h"),
    (86400.0, "1 days"), (3 * 86400.0, "3 days"), (3.15e7, "1 years"), (6.3e7, "2 years"),
    (math.inf, "forever")])
def test_compute_time_is_shown_in_the_largest_unit_it_fills(seconds, text):
    assert limits._duration(seconds) == text


def test_check_refuses_in_one_line_with_the_hint_for_what_was_exceeded():
    limits.check(Work("fits", 1, 1, 1, 1, 1.0), LIM, "s.toml", "never shown")  # no error
    memory = Work("a run", 1, 1, 1, 1, 2e9)
    with pytest.raises(ScenarioError) as err:
        limits.check(memory, LIM, "s.toml", "use a shorter duration", "--summary-only")
    assert str(err.value) == ("s.toml: a run would take 2 GB of memory (limit 1 GB, [limits] "
                              "max_memory_gb); use a shorter duration or --summary-only")
    both = Work("a run", 101, 1, 1, 1, 2e9)  # the memory hint alone would not do
    with pytest.raises(ScenarioError) as err:
        limits.check(both, LIM, "s.toml", "use a shorter duration", "--summary-only")
    assert str(err.value) == (
        "s.toml: a run would take 101 periods per run (limit 100, [limits] max_steps_per_run); "
        "2 GB of memory (limit 1 GB, [limits] max_memory_gb); use a shorter duration")
    with pytest.raises(ScenarioError, match=r"max_memory_gb\); use a shorter duration$"):
        limits.check(memory, LIM, "s.toml", "use a shorter duration")

