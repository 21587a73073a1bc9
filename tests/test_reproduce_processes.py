"""How `reproduce` spreads its work: the Fig 29 boundary in a process of its own
(reproduction.SweepProcess) gives what the same call gives here, its errors and its death
reach the command, and it is stopped on the way out; the workers' jobs; the garbage
collector frozen only while the workers run; freed memory kept for the next runs."""

import gc
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.reproduce import reproduction

DURATION = 0.5  # s: short runs (the boundary's result is compared, not judged)


def _never_stop():
    pass


def test_the_sweep_process_gives_what_the_call_gives_here():
    here_summary, here_grid = reproduction.sensitivity(DURATION)
    with reproduction.SweepProcess(DURATION) as proc:
        summary, grid, seconds = proc.result(_never_stop)
    assert summary == here_summary and set(seconds) == {"sweep"} and seconds["sweep"] > 0
    assert grid["meta"] == here_grid["meta"] and grid["maps"].keys() == here_grid["maps"].keys()
    for k, v in here_grid["maps"].items():
        np.testing.assert_array_equal(grid["maps"][k], v, err_msg=k)  # NaN where NaN
    assert not proc.process.is_alive()


def test_an_error_in_the_sweep_process_is_raised_where_its_result_is_awaited():
    with reproduction.SweepProcess(DURATION, model="no_such_plant") as proc, \
            pytest.raises(Exception, match="no_such_plant"):
        proc.result(_never_stop)


def test_a_sweep_process_killed_outright_is_an_error_not_a_wait():
    with reproduction.SweepProcess(60.0) as proc:
        os.kill(proc.process.pid, signal.SIGKILL)
        with pytest.raises(RuntimeError, match="ended without its result"):
            proc.result(_never_stop)


def test_a_sweep_process_whose_command_is_gone_ends_quietly(capfd):
    proc = reproduction.SweepProcess(DURATION)
    proc._conn.close()  # nobody reads any more (a command killed outright)
    proc.process.join(120)
    assert proc.process.exitcode == 0 and "Traceback" not in capfd.readouterr().err


class Stop(Exception):
    pass


def _stop():
    raise Stop


def test_a_stopped_command_stops_the_sweep_process_at_once():
    with pytest.raises(Stop), reproduction.SweepProcess(60.0) as proc:  # ~10 s of runs
        proc.result(_stop)
    assert not proc.process.is_alive() and proc.process.exitcode == -signal.SIGTERM


def test_the_jobs_are_the_cases_then_their_r_alternatives():
    scenarios = {n: load_case(n) for n in (3, 1, 2)}
    assert [(kind, n) for kind, n, _ in reproduction.jobs(scenarios)] == \
        [("case", 3), ("case", 1), ("case", 2),
         ("alternative", 3), ("alternative", 1), ("alternative", 2)]


def test_the_collector_is_frozen_only_inside_the_block():
    assert gc.get_freeze_count() == 0
    with pytest.raises(Stop), reproduction._gc_frozen():
        assert gc.get_freeze_count() > 0
        raise Stop
    assert gc.get_freeze_count() == 0


#: Six rounds of eight arrays of a 60 s run's size (60,001 x 6 doubles: 2.9 MB), allocated,
#: written and freed; the minor page faults of the rounds in a fresh process.
ROUNDS = """
import resource, sys
import numpy as np
from sbr_codegen.studies.reproduce.reproduction import keep_freed_memory
if sys.argv[1] == "kept":
    assert keep_freed_memory()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(6):
    arrays = [np.ones((60_001, 6)) for _ in range(8)]
    del arrays
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""
PAGES = 8 * 60_001 * 6 * 8 // 4096  # one round's pages


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_memory_serves_the_next_arrays():
    """Kept, only the first round faults its pages in (measured: 1.0 round's worth of
    faults); by default every round does again (6.0), so 1.5 and 3 rounds separate them."""
    faults = {how: int(subprocess.run([sys.executable, "-c", ROUNDS, how], check=True,
                                      capture_output=True, text=True).stdout)
              for how in ("kept", "default")}
    assert faults["kept"] <= 1.5 * PAGES < 3 * PAGES <= faults["default"], faults
