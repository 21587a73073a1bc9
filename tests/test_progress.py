"""Progress on the long commands (issue 25): a bar only on a terminal, never under CI or
with machine output; the counts the bars are given add up to the work done."""

from __future__ import annotations

import io

import pytest

from sbr_codegen.cli import progress
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies import crosscheck


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(("tty", "ci", "quiet", "drawn"), [
    (True, None, False, True), (False, None, False, False),
    (True, "true", False, False), (True, None, True, False)])
def test_a_bar_is_drawn_on_a_terminal_only(monkeypatch, tty, ci, quiet, drawn):
    """Drawn where stderr is a terminal, unless ``$CI`` is set or machine output (``--json``)
    was asked for; where not drawn, :func:`progress.say` still prints its line."""
    err = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    with progress.bar(3, "case", quiet=quiet) as b:
        assert b.disable is not drawn
        b.update(3)
        progress.say(b, "case 1: holds")
    assert "case 1: holds" in err.getvalue()
    assert ("3/3" in err.getvalue()) is drawn


def test_crosscheck_runs_are_told_batch_by_batch_and_unchanged_by_batching():
    """The crosscheck's runs in batches of RUNS_PER_BATCH per thread give the same outcomes
    as one batch, and the counts told add up to the runs (what ``n_runs`` totals)."""
    sc = load_case(1).with_changes(duration=0.2)
    jobs = [(sc, c) for c in crosscheck.EVERY] * 3  # 12 runs: batches of 4, 4, 4 on 1 thread
    told: list[int] = []
    batched = crosscheck._run_all(jobs, 1, told.append)
    assert told == [crosscheck.RUNS_PER_BATCH] * (len(jobs) // crosscheck.RUNS_PER_BATCH)
    assert batched == crosscheck._run_all(jobs, len(jobs) // crosscheck.RUNS_PER_BATCH + 1)


def test_the_crosscheck_bar_totals_the_runs_parts_3_and_5_make(monkeypatch):
    """``n_runs`` (the bar's total) is the number of runs parts 3 and 5 ask for."""
    asked: list[int] = []

    def count(jobs, threads, progress=None):
        asked.append(len(jobs))
        return [None] * len(jobs)

    monkeypatch.setattr(crosscheck, "_run_all", count)
    cases_ = crosscheck.scenarios(0.2, (1, 2))
    crosscheck.cases(cases_)
    crosscheck.differences(cases_)
    assert sum(asked) == crosscheck.n_runs(cases_) and len(asked) == 2
