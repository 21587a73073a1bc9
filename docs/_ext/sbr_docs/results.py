"""The results pages' inputs, produced by the build itself: `sbr-codegen reproduce` and
`sbr-codegen audit` run as the user runs them (full runs, their default settings), in the
background while the tutorials execute, and what each page must say about where its
numbers come from (command, commit, date, machine, time taken).

The calibration (about 100 s of CPU) and the MuJoCo crosscheck (about 80 s) are not run
here, more than the build's budget: their pages read the committed outputs of
``docs/data/<name>/`` and their provenance, refreshed by ``make docs-calibration`` and
``make docs-crosscheck`` (:func:`refresh`).
"""

from __future__ import annotations

import datetime
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from sbr_codegen.timing import machine

ROOT = Path(__file__).resolve().parents[3]
#: The runs of a build: name -> the command's arguments after ``sbr-codegen`` (``{out}``:
#: the run's output folder).
RUNS = {"reproduce": ("reproduce", "--out", "{out}"), "audit": ("audit", "--out", "{out}")}
#: The runs whose outputs are committed: name -> the command after ``sbr-codegen``.
COMMITTED = {"calibration": ("calibrate", "--out", "docs/data/calibration"),
             "crosscheck": ("crosscheck", "--out", "docs/data/crosscheck")}
DATA = ROOT / "docs" / "data"
CALIBRATION = DATA / "calibration"


def commit() -> str:
    """The checkout's commit, with ``+ changes`` when the work tree differs from it.

    Returns
    -------
    str
        The short hash (or "unknown commit" outside a git checkout).
    """
    try:
        sha = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT, text=True,
                             capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, text=True, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown commit"
    return sha + (" + uncommitted changes" if dirty.strip() else "")


@dataclass
class Run:
    """One command running in the background for the results pages."""

    name: str
    out: Path
    args: tuple[str, ...]
    process: subprocess.Popen
    log: Path
    started: float
    date: str
    seconds: float | None = None

    def wait(self) -> None:
        """Wait for the command; RuntimeError with its output's tail if it failed."""
        if self.seconds is not None:
            return
        code = self.process.wait()
        self.seconds = time.perf_counter() - self.started
        if code != 0:
            tail = self.log.read_text(encoding="utf-8", errors="replace")[-3000:]
            raise RuntimeError(f"`sbr-codegen {' '.join(self.args)}` exited {code}:\n{tail}")

    def provenance(self) -> str:
        """Where the page's numbers come from (Markdown, one paragraph)."""
        shown = " ".join(a if a != str(self.out) else f"docs/_generated/results/{self.name}"
                         for a in self.args)
        return (f"Every number and figure of this page was computed by this build of the "
                f"site: `sbr-codegen {shown}`, run on {self.date} at commit "
                f"{commit()}, on {machine()}; it took {self.seconds:.0f} s of wall time "
                "while the tutorials ran beside it.")


def start(folder: Path) -> dict[str, Run]:
    """Start every run of :data:`RUNS` in the background, each into ``folder/<name>``.

    Parameters
    ----------
    folder : Path
        Where the runs write (emptied first).

    Returns
    -------
    dict of str to Run
        The running commands by name.
    """
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    runs = {}
    for name, template in RUNS.items():
        out = folder / name
        args = tuple(a.format(out=out) for a in template)
        log = folder / f"{name}.log"
        with log.open("w", encoding="utf-8") as f:
            proc = subprocess.Popen([sys.executable, "-m", "sbr_codegen", *args], cwd=ROOT,
                                    stdout=f, stderr=subprocess.STDOUT,
                                    env={**os.environ, "MPLBACKEND": "Agg"})
        date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
        runs[name] = Run(name, out, args, proc, log, time.perf_counter(), date)
    return runs


def refresh(name: str) -> None:
    """Run the committed run ``name`` (:data:`COMMITTED`) into ``docs/data/<name>/`` and
    write its provenance (``make docs-calibration``, ``make docs-crosscheck``).

    Parameters
    ----------
    name : str
        A key of :data:`COMMITTED`.
    """
    args = COMMITTED[name]
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    load, code = os.getloadavg()[0], commit()  # before the run rewrites the tracked outputs
    t0, usage = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "sbr_codegen", *args], cwd=ROOT, check=True,
                   env={**os.environ, "MPLBACKEND": "Agg"})
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - usage.ru_utime - usage.ru_stime
    info = {"command": "sbr-codegen " + " ".join(args), "date": date, "commit": code,
            "machine": machine(), "load_average_at_start": round(load, 2),
            "wall_seconds": round(time.perf_counter() - t0, 1), "cpu_seconds": round(cpu, 1)}
    (DATA / name / "provenance.json").write_text(json.dumps(info, indent=1) + "\n",
                                                 encoding="utf-8")


def provenance(name: str) -> str:
    """Where a committed run's page gets its numbers (Markdown, one paragraph).

    Parameters
    ----------
    name : str
        A key of :data:`COMMITTED`.

    Returns
    -------
    str
        The committed run's command, date, commit, machine and times.
    """
    p = json.loads((DATA / name / "provenance.json").read_text(encoding="utf-8"))
    return (f"The numbers of this page are the committed outputs of one run, not of this "
            f"build (it takes about {p['cpu_seconds']:.0f} s of CPU, more than the site's "
            f"build may spend): `{p['command']}`, run on {p['date']} at commit "
            f"{p['commit']}, on {p['machine']} (load average {p['load_average_at_start']} at "
            f"its start); {p['wall_seconds']:.0f} s of wall time, {p['cpu_seconds']:.0f} s of "
            f"CPU. `make docs-{name}` runs it again and rewrites them.")


if __name__ == "__main__":
    refresh(sys.argv[1] if len(sys.argv) > 1 else "calibration")
