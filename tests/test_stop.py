"""A command stopped by a signal leaves nothing behind: SIGTERM unwinds as Ctrl-C does
(staging folder removed, worker processes stopped, one line, exit 143), and the staging
folder of a run killed outright (SIGKILL) is removed by the next run into the same --out."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sbr_codegen import atomic, cli

pytestmark = pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")


def _children(pid: int) -> set[int]:
    """The live child processes of ``pid`` (from /proc; zombies are not running)."""
    out = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            children = (task / "children").read_text().split()
        except FileNotFoundError:  # the thread ended since the folder was listed
            continue
        for child in children:
            if _running(int(child)):
                out.add(int(child))
    return out


def _running(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"


def _wait_for(condition, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


def test_sigterm_during_reproduce_leaves_nothing_behind(tmp_path):
    out = tmp_path / "results"
    proc = subprocess.Popen([sys.executable, "-m", "sbr_codegen", "reproduce", "--out", str(out),
                             "--jobs", "2", "--duration", "20"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        staged = lambda: [p for p in tmp_path.glob(".results.*") if p.is_dir()]  # noqa: E731
        _wait_for(lambda: staged() and len(_children(proc.pid)) >= 2 or proc.poll() is not None)
        assert proc.poll() is None, proc.communicate()
        workers = _children(proc.pid)
        time.sleep(0.5)  # the workers are inside their first cases
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM == 143, err
    last = err.strip().splitlines()[-1]
    assert last == "sbr-codegen: terminated (SIGTERM); nothing written", err
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())  # no staging folder, no results
    assert not any(_running(w) for w in workers)  # stopped, not finishing their cases


def test_sigterm_in_process_returns_143_and_restores_the_handler(monkeypatch, tmp_path, capsys):
    from sbr_codegen.cli import simulate

    def killed(args):
        with atomic.staged_folder(tmp_path / "out") as folder:
            (folder / "partial.txt").write_text("half")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises before this ends
        return 0

    monkeypatch.setattr(simulate, "run", killed)
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["simulate", "--case", "1"]) == 143
    assert signal.getsignal(signal.SIGTERM) is before
    assert capsys.readouterr().err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_stale_staging_folder_of_a_killed_run_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "run"
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # a process that has ended: its PID names no live process
    stale = tmp_path / f".run.{gone.pid}.abc_1234"
    live = tmp_path / f".run.{os.getpid()}.zzzz9999"  # a run still going: kept
    other = tmp_path / ".run.backup"  # not a staging folder's name: kept
    for folder in (stale, live, other):
        (folder / "case1").mkdir(parents=True)
        (folder / "case1" / "timeseries.npz").write_bytes(b"half")
    killed = subprocess.Popen([sys.executable, "-m", "sbr_codegen", "simulate", "--case", "1",
                               "--duration", "30", "--out", str(out)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: len(list(tmp_path.glob(f".run.{killed.pid}.*"))) == 1)
    killed.send_signal(signal.SIGKILL)  # no chance to clean up
    killed.wait()
    left = list(tmp_path.glob(f".run.{killed.pid}.*"))
    assert len(left) == 1 and not out.exists()
    assert cli.main(["simulate", "--case", "1", "--duration", "0.1", "--out", str(out)]) == 0
    assert not stale.exists() and not left[0].exists()
    assert live.exists() and other.exists() and (out / "summary.json").exists()
